use super::{Failure, Outcome, PlotArgs};
use crate::lander::LanderModel;

pub fn plot(a: PlotArgs) -> Outcome {
    let data = crate::record::read_bag(&a.bag).map_err(Failure::input)?;
    if data.wrench.is_empty() && data.arm.is_empty() && data.odom.is_empty() {
        return Err(Failure::input(anyhow::anyhow!(
            "{}: none of /tag/wrench, /tag/arm_state, /spacecraft/odom found (topics: {})",
            a.bag.display(),
            data.topics
                .iter()
                .map(|t| t.topic.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    if let Some(d) = &data.damage {
        eprintln!("warning: {}: {d}", a.bag.display());
    }
    // the spring threshold, from the bag's own URDF when it carries one
    let threshold = data
        .robot_description
        .as_deref()
        .and_then(|u| LanderModel::from_urdf(u, "/robot_description").ok())
        .map(|l| l.spring.threshold_n);
    let title = a
        .bag
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    // the bag holds the samples only: the run's per-step peak is in its summary
    crate::plot::touchdown(&data, &title, threshold, None, &a.out).map_err(Failure::runtime)?;
    println!("wrote {}", a.out.display());
    Ok(0)
}
