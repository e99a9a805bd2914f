//! JSON Schemas of the fopd topics (`/fopd/request`, `/fopd/response`, `/fopd/stats`), the
//! forms of [`crate::record`]. The Foxglove topics use the protobuf schemas of the
//! `foxglove` crate (see [`crate::scene`]).

const NUM_SCHEMA: &str =
    r#"{"oneOf":[{"type":"number"},{"type":"string","enum":["NaN","inf","-inf"]}]}"#;

/// The schema of `/fopd/request` ([`crate::record::LogRequest`]).
pub fn request_schema() -> String {
    format!(
        r#"{{"title":"fopd.Request","type":"object","properties":{{
"id":{{"type":"integer"}},"t_ns":{{"type":"integer"}},"client":{{"type":"string"}},
"kind":{{"type":"string"}},"seq":{{"type":"integer"}},"session":{{"type":"integer"}},"flags":{{"type":"integer"}},
"wrench":{{"type":"array","items":{n}}},"pose":{{"type":"array","items":{n}}},"carried_over":{{"type":"boolean"}},
"grasp":{{"type":"object","properties":{{"objective":{{"type":"string"}},"contacts_len":{{"type":"integer"}},"object_size":{{"type":"array","items":{n}}},
"settings":{{"type":"object","properties":{{"rel_tol":{n},"abs_tol":{n},"max_newton_steps":{{"type":"integer"}},"warm_start":{{"type":"boolean"}},"warm_start_max_steps":{{"type":"integer"}},"method":{{"type":"string"}},"upper_target":{n},"lower_target":{n}}}}},
"requested":{{"type":"object","properties":{{"rel_tol":{n},"abs_tol":{n},"max_newton_steps":{{"type":"integer"}},"warm_start":{{"type":"integer"}},"objective":{{"type":"integer"}},"warm_start_max_steps":{{"type":"integer"}},"method":{{"type":"integer"}}}}}},
"limits":{{"type":"object","properties":{{"max_contacts":{{"type":"integer"}},"newton_step_cap":{{"type":"integer"}},"rel_tol":{n},"abs_tol":{n},"max_newton_steps":{{"type":"integer"}}}}}},
"contacts":{{"type":"array","items":{{"type":"object","properties":{{"position":{{"type":"array","items":{n}}},"normal":{{"type":"array","items":{n}}},"tangent":{{"type":"array","items":{n}}},"mu":{n},"torsion":{n},"max_normal":{n},"min_normal":{n},"model":{{"type":"integer"}},"flags":{{"type":"integer"}}}}}}}}}}}}}}}}"#,
        n = NUM_SCHEMA
    )
}

/// The schema of `/fopd/response` ([`crate::record::LogResponse`]).
pub fn response_schema() -> String {
    format!(
        r#"{{"title":"fopd.Response","type":"object","properties":{{
"id":{{"type":"integer"}},"t_ns":{{"type":"integer"}},"client":{{"type":"string"}},"seq":{{"type":"integer"}},"session":{{"type":"integer"}},
"code":{{"type":"string"}},"status":{{"type":"string"}},"value":{n},"lower_bound":{n},"f_max":{n},
"dual":{{"type":"array","items":{n}}},"newton_steps":{{"type":"integer"}},"phase1_steps":{{"type":"integer"}},
"warm_started":{{"type":"boolean"}},"solve_ns":{{"type":"integer"}},"handle_ns":{{"type":"integer"}},
"forces":{{"type":"array","items":{{"type":"array","items":{n}}}}},
"error":{{"type":"object","properties":{{"field":{{"type":["string","null"]}},"contact":{{"type":["integer","null"]}},"message":{{"type":"string"}}}}}}}}}}"#,
        n = NUM_SCHEMA
    )
}

/// The schema of `/fopd/stats`.
pub const STATS_SCHEMA: &str = r#"{"title":"fopd.Stats","type":"object","properties":{"t_ns":{"type":"integer"},"records":{"type":"integer"},"dropped":{"type":"integer"},"dropped_queue_full":{"type":"integer"},"dropped_write_error":{"type":"integer"},"file_index":{"type":"integer"},"sync_lag_max_ns":{"type":"integer"},"synced_late":{"type":"integer"}}}"#;

#[cfg(test)]
mod tests {
    #[test]
    fn schemas_are_valid_json() {
        for s in [
            super::request_schema(),
            super::response_schema(),
            super::STATS_SCHEMA.to_string(),
        ] {
            serde_json::from_str::<serde_json::Value>(&s).unwrap();
        }
    }
}
