use super::{BagDiffArgs, BagInfoArgs, Failure, Outcome};

/// One message as `twin bag diff` compares it.
#[derive(PartialEq)]
struct Msg {
    topic: String,
    sequence: u32,
    log_time: u64,
    publish_time: u64,
    data: Vec<u8>,
}

/// A bag's messages in file order; a broken record ends the list (a bag
/// cut short by a crash) and is reported.
fn messages(path: &std::path::Path) -> Result<(Vec<Msg>, Option<String>), Failure> {
    let bytes = std::fs::read(path)
        .map_err(|e| Failure::input(anyhow::anyhow!("{}: {e}", path.display())))?;
    let opts = mcap::read::Options::ValidateChunkCrcs.into();
    let stream = mcap::MessageStream::new_with_options(&bytes, opts)
        .map_err(|e| Failure::input(anyhow::anyhow!("{}: {e}", path.display())))?;
    let mut out = vec![];
    for m in stream {
        match m {
            Ok(m) => out.push(Msg {
                topic: m.channel.topic.clone(),
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
                data: m.data.into_owned(),
            }),
            Err(e) => return Ok((out, Some(e.to_string()))),
        }
    }
    Ok((out, None))
}

/// Whether two bags hold the same messages (and neither is damaged).
pub(super) fn same_messages(a: &std::path::Path, b: &std::path::Path) -> Result<bool, Failure> {
    let (ma, da) = messages(a)?;
    let (mb, db) = messages(b)?;
    Ok(da.is_none() && db.is_none() && ma == mb)
}

pub fn diff(a: BagDiffArgs) -> Outcome {
    let (ma, da) = messages(&a.a)?;
    let (mb, db) = messages(&a.b)?;
    for (p, d) in [(&a.a, &da), (&a.b, &db)] {
        if let Some(e) = d {
            println!("damage    {}: {e} (compared up to it)", p.display());
        }
    }
    let first = ma.iter().zip(&mb).position(|(x, y)| x != y);
    match first {
        None if ma.len() == mb.len() => {
            let mut topics: Vec<&str> = ma.iter().map(|m| m.topic.as_str()).collect();
            topics.sort_unstable();
            topics.dedup();
            println!(
                "same      {} messages on {} topics (topic, sequence, log and publish time, bytes)",
                ma.len(),
                topics.len()
            );
            Ok(0)
        }
        None => {
            println!(
                "differ    {} has {} messages, {} has {}; the first {} are the same",
                a.a.display(),
                ma.len(),
                a.b.display(),
                mb.len(),
                ma.len().min(mb.len())
            );
            Ok(1)
        }
        Some(k) => {
            let (x, y) = (&ma[k], &mb[k]);
            let what = if x.topic != y.topic {
                format!("topic {} against {}", x.topic, y.topic)
            } else if x.log_time != y.log_time || x.sequence != y.sequence {
                format!(
                    "{}: sequence {} at {} ns against sequence {} at {} ns",
                    x.topic, x.sequence, x.log_time, y.sequence, y.log_time
                )
            } else {
                format!("{} at {} ns: the message bytes differ", x.topic, x.log_time)
            };
            println!(
                "differ    at message {k} of {}: {what}",
                ma.len().max(mb.len())
            );
            Ok(1)
        }
    }
}

pub fn info(a: BagInfoArgs) -> Outcome {
    let d = crate::record::read_bag(&a.bag).map_err(Failure::input)?;
    if a.json {
        let topics: Vec<_> = d
            .topics
            .iter()
            .map(|t| {
                serde_json::json!({"topic": t.topic, "type": t.msg_type, "encoding": t.encoding,
                                   "count": t.count, "decoded": t.decoded, "error": t.error})
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({"bag": a.bag.display().to_string(), "profile": d.profile, "library": d.library,
                               "messages": d.messages, "topics": topics, "damage": d.damage,
                               "has_robot_description": d.robot_description.is_some(),
                               "has_scenario": d.scenario.is_some()})
        );
    } else {
        println!("bag       {}", a.bag.display());
        println!(
            "profile   {} (written by {})",
            d.profile,
            if d.library.is_empty() {
                "?"
            } else {
                &d.library
            }
        );
        println!("messages  {}", d.messages);
        println!(
            "{:<24} {:<36} {:>8} {:>8}",
            "topic", "type", "count", "used"
        );
        for t in &d.topics {
            println!(
                "{:<24} {:<36} {:>8} {:>8}",
                t.topic, t.msg_type, t.count, t.decoded
            );
            if let Some(e) = &t.error {
                println!("    decode error: {e}");
            }
        }
        if let Some(e) = &d.damage {
            println!("damage    {e}");
        }
    }
    Ok(0)
}
