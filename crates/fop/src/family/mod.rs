//! Families of FOPs (§II-F, §VII): force closure, instant forces, worst case over a wrench
//! box, contact search, trajectories — built on warm start and short-circuiting.
