//! How `main` prints an error: the chain of messages joined with ": ", each cause
//! once. A library error may print its cause in its message and also declare it as
//! its source; then the source's text would follow a message that already states it,
//! so a cause whose text is already printed is skipped. A context that the next
//! message repeats whole (a bare path) adds nothing either. A library message that
//! names a setting gets the flag of that setting (`flags`).

/// The error and its causes, outermost first, without repeats; a message naming a
/// setting is followed by the flag that sets it ([`crate::flags::hint`]).
pub fn render(e: &anyhow::Error) -> String {
    join(
        e.chain()
            .map(|c| (c.to_string(), crate::flags::hint(c)))
            .collect(),
    )
}

/// The messages joined, each with its flag hint; repeats are found by the messages
/// alone (a cause's text inside the message before carries no hint).
fn join(messages: Vec<(String, String)>) -> String {
    let mut out = String::new();
    for (i, (m, hint)) in messages.iter().enumerate() {
        let m = m.trim();
        // Empty, or a cause already printed (the message before states its text).
        if m.is_empty() || out.contains(m) {
            continue;
        }
        // A context (e.g. the bare path) that the next message states in full.
        if messages
            .get(i + 1)
            .is_some_and(|(next, _)| next.contains(m))
        {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(m);
        out.push_str(hint);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chain(parts: &[&str]) -> String {
        join(
            parts
                .iter()
                .map(|s| (s.to_string(), String::new()))
                .collect(),
        )
    }

    #[test]
    fn each_cause_is_printed_once() {
        let enoent = "No such file or directory (os error 2)";
        assert_eq!(
            chain(&[
                "nope.toml",
                &format!("cannot read nope.toml: {enoent}"),
                enoent
            ]),
            format!("cannot read nope.toml: {enoent}")
        );
        assert_eq!(
            chain(&["cannot open x.csv", enoent]),
            format!("cannot open x.csv: {enoent}")
        );
        assert_eq!(
            chain(&["x.csv", "line 3, column 2: not a number"]),
            "x.csv: line 3, column 2: not a number"
        );
        assert_eq!(
            chain(&["simulated calibration", ""]),
            "simulated calibration"
        );
    }

    #[test]
    fn a_message_naming_a_setting_is_followed_by_its_flag_once() {
        let inner = "no stream: waited 1.0 s";
        let flags = " (--instance, --wait-subscribers)".to_string();
        assert_eq!(
            join(vec![
                (
                    format!("{inner} (or wait for no subscribers)"),
                    String::new()
                ),
                (inner.to_string(), flags),
            ]),
            format!("{inner} (or wait for no subscribers)")
        );
        let e = anyhow::Error::new(mimu::pipeline::publisher::PublishError::AlreadyPublishing {
            service: "mimu/a/raw".into(),
        })
        .context("cannot start");
        assert_eq!(
            render(&e),
            "cannot start: another publisher already streams on mimu/a/raw: stop it, or use \
             another instance name (--instance)"
        );
    }
}
