//! The fop daemon and its client library.
