use super::{BagInfoArgs, Failure, Outcome};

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
