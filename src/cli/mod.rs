//! The command line: clap types here, one module per subcommand returning an
//! outcome, and the only place that decides exit codes:
//! 0 success, 1 runtime failure, 2 bad input (file and key named),
//! 130 interrupted by Ctrl-C (the bag is still finished and readable).

mod bag;
mod bed;
mod bench;
mod calibrate;
mod case;
mod check;
mod estimate;
mod node;
mod plot;
mod replay;
mod run;
mod slurm;
mod study;
mod sweep;
mod validate;

use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "twin",
    version,
    about = "Digital twin of the OSIRIS-REx TAGSAM touchdown on asteroid regolith",
    long_about = "Digital twin of a spacecraft touching down on asteroid regolith, built around \
NASA's OSIRIS-REx TAGSAM sampler at Bennu. Runs touchdown scenarios with a reduced-order \
model (empirical force laws and the arm's constant-force spring) or a soft-sphere DEM of the \
grains (model = \"dem\"), records ROS 2 style MCAP bags, plots them, inverts them for the \
regolith, and validates the force laws against lab data.",
    after_help = "Examples:\n  \
twin run                                  # the embedded default scenario (Bennu, Nightingale)\n  \
twin run scenarios/tagsam_cohesive.toml --out out/cohesive.mcap --json\n  \
twin plot out/bennu-nightingale.mcap --out fig.png\n  \
twin validate laws --plot out/lab.png\n  \
twin bag info out/bennu-nightingale.mcap\n  \
twin replay bags/tag.mcap                 # what regolith did the touchdown feel?\n  \
twin node --localhost-only --record out/session.mcap   # the twin as a ROS 2 node\n  \
twin check scenarios/*.toml\n  \
twin bed build --kind porous --packing 0.3   # a regolith bed, built once and cached\n  \
twin run scenarios/dem_friction_high.toml  # DEM touchdown on a grain bed (built on first use)\n  \
twin sweep scenarios/dem_porous_p30.toml --set approach.speed_mps=0.05,0.1,0.2 --fit\n  \
twin calibrate repose --table              # angle of repose against the study's calibration\n  \
twin bench impact --bed ../shared/bench/bed_20k.data"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a touchdown scenario and record it as an MCAP bag
    #[command(after_help = "Examples:\n  \
twin run                                   # embedded scenarios/bennu_nightingale.toml -> out/bennu-nightingale.mcap\n  \
twin run scenarios/lab/case08_steel_glass_beads.toml --json\n  \
twin run scenarios/tagsam_dense.toml --out out/dense.mcap --csv out/dense.csv\n  \
twin run --real-time-factor 1             # pace the run to the wall clock (Ctrl-C finishes the bag)\n  \
twin run scenarios/dem_friction_high.toml --vtp out/vtp   # DEM touchdown, with ParaView snapshots\n  \
twin run scenarios/study_friction_high.toml --checkpoint out/sfh.ckpt   # state every 10 min and on Ctrl-C/SIGTERM\n  \
twin run --resume out/sfh.ckpt            # go on where it stopped: same bits as one uninterrupted run")]
    Run(RunArgs),
    /// Run one scenario over several values of some of its keys; table, power-law fit, overlay plot
    #[command(after_help = "Examples:\n  \
twin sweep scenarios/dem_porous_p30.toml --set approach.speed_mps=0.05,0.1,0.2,0.4 --fit --plot out/drag.png\n  \
twin sweep scenarios/dem_cohesive.toml --set grains.cohesion_pa=0,50,200 --plot out/cohesion.png\n  \
twin sweep scenarios/tagsam_cohesive.toml --set regolith.cohesion_pa=0,100,300,1000 --json\n\n\
On a cluster (Slurm), the same sweep as a job array, one task per case:\n  \
twin sweep scenarios/study_friction_high.toml --set grains.beta=0.1,0.5,0.9 --slurm out/beta --time 4:00:00\n  \
twin sweep collect out/beta               # table, fit, figure; which cases are missing and why\n  \
twin sweep collect out/beta --resubmit    # send only the missing or failed cases again\n  \
twin sweep run out/beta                   # or run the same directory here, without Slurm\n\n\
Several --set are zipped (the k-th values go together), not crossed. The sweep's directory \
(--out-dir, or --slurm DIR) [default: out/sweep-<scenario name>/] holds sweep.json (the cases) and \
cases/N/ per case: scenario.json (resolved), run.mcap, summary.json, and while it runs run.ckpt \
(every 10 minutes and on Ctrl-C or SIGTERM; the case goes on from it next time). A finished case \
is kept and skipped when the sweep runs again with the same twin version and the same resolved \
scenario. The table goes to DIR/table.json and the figure to DIR/sweep.png.")]
    Sweep(SweepCmd),
    /// Rerun a campaign of the founding study (its DEM grid), keep each run, tabulate and fit
    #[command(
        long_about = "Rerun one of the founding study's DEM campaigns. Each row is a `twin run` of \
the campaign's base scenario with some keys set (--list prints the command that reruns it alone). \
A finished row keeps its bag and record in DIR/runs/ (NN.mcap, NN.json) and is skipped when the \
campaign runs again with the same twin version and the same resolved scenario, so a campaign too \
long for one sitting resumes where it stopped (a row in progress writes a checkpoint every 10 \
minutes and on Ctrl-C or SIGTERM, runs/NN.ckpt, and goes on from it next time; --rerun runs a kept \
row again beside it and keeps the stored files when the summary and every bag message repeat). After the runs, every finished row goes into DIR/CAMPAIGN.json and DIR/CAMPAIGN.csv \
with the campaign's fits and figure.\n\n\
packing: porous beds (the study-porous preset) at P 0.15-0.40, grain density 2.2 and 3.0 g/cm^3, \
phi 35 and 19 deg (rows of friction-calibration.csv), zero g, the head at 0.1 m/s and, at P 0.30 \
and 0.40, at 0.1-0.5 m/s; each run lasts until the head has moved 4 cm past its first grain. Fits law 4 (K mu P rho_g A \
U^n) and, per speed series, laws with an intercept in U^(4/3) and U^2.\n\
friction: the 23 rows of friction-calibration.csv as the grains of the touchdown on the \
study-settled bed (5 s).\n\
cohesion: the study-cohesive bed (210 000 grains in a 90 cm bowl, bonded as it settled) at the grain-grain \
cohesive strength sigma_c 0, 25, 50, 150, 300 Pa. sigma_c is the bed's, as the study defines it \
(P N_c f_c / (4 r^2)): the campaign first measures S = sigma_c / c on the bed and runs the tensile \
test at each sigma_c (as `twin calibrate cohesion`; kept in DIR/calibration.json for this build, \
bed file and cube, and never run by --collect), then sets each \
row's contact cohesion grains.cohesion_pa = sigma_c / S.",
        after_help = "Examples:\n  \
twin study packing --list                 # the rows, their state and the command for each\n  \
twin study packing                        # all rows not yet done -> docs/study/packing/\n  \
twin study packing --rows 1-9             # the P 0.30 speed series\n  \
twin study packing --rows 3 --rerun       # run row 3 again: same outputs to the bit?\n  \
twin study friction --rows 12 --out out/friction\n  \
twin study friction --bed study-cohesive --rows 12   # the same grains on the cohesive bowl -> docs/study/friction-study-cohesive/\n  \
twin study cohesion --list                # calibrates the bed first (minutes), then lists the rows"
    )]
    Study(StudyArgs),
    /// Run the twin as a ROS 2 node beside GNC software: publishes what the spacecraft
    /// feels, takes approach commands, and is the /clock
    #[command(
        long_about = "Run the twin as the ROS 2 node /tag/touchdown_twin (DDS through ros2-client; \
no ROS install needed). Publishes /tag/wrench, /tag/arm_state, /joint_states, /spacecraft/odom, \
/spacecraft/imu (reliable), /clock (rosgraph_msgs/Clock, best effort: the twin is the clock) and \
/robot_description (transient local), and the URDF's frames: /tf_static (transient local) and /tf \
(the bus in `surface`, the head on its spring joint). Subscribes /tag/approach_cmd (twin_msgs/ApproachCommand: \
MODE_VELOCITY holds velocity_mps.z with a bounded controller, MODE_FORCE applies force_n.z, \
MODE_COAST cuts thrust; the first command replaces the scenario's scheduled back-away), the \
standard /spacecraft/cmd_vel (geometry_msgs/TwistStamped: hold twist.linear.z) and \
/spacecraft/cmd_thrust (geometry_msgs/WrenchStamped: thrust wrench.force.z), and \
/twin/reset (std_msgs/Empty: restart the touchdown; the clock keeps running). Lockstep services: \
/twin/set_running (std_srvs/SetBool: run or pause), /twin/step (twin_msgs/Step: N samples, then \
pause), /twin/run_until (twin_msgs/RunUntil: to a simulation time, then pause), /twin/reset \
(std_srvs/Trigger). Bad commands \
(NaN/inf, unknown mode, |velocity| > 5 m/s, |force| > 5000 N) are logged naming the field and \
ignored. The DDS domain is ROS_DOMAIN_ID (default 0). Logs go to stderr (RUST_LOG, default \
warn,twin=info,rustdds::network::udp_sender=error); the session report goes to stdout at exit (Ctrl-C).",
        after_help = "Examples:\n  \
twin node --localhost-only                       # default scenario, 100 Hz, wall-clock time\n  \
twin node scenarios/tagsam_dense.toml --rate 1000 --record out/session.mcap\n  \
ROS_DOMAIN_ID=7 twin node --real-time-factor 0 --duration 12 --json   # as fast as possible, then exit\n  \
twin node scenarios/dem_quick.toml --paused     # lockstep: time moves only through the services\n\n\
Commands from a ROS 2 shell:\n  \
ros2 topic pub --once /tag/approach_cmd twin_msgs/msg/ApproachCommand '{mode: 0, velocity_mps: {z: 0.1}}'\n  \
ros2 topic pub --once /spacecraft/cmd_vel geometry_msgs/msg/TwistStamped '{twist: {linear: {z: 0.2}}}'\n  \
ros2 topic pub --once /twin/reset std_msgs/msg/Empty '{}'\n  \
ros2 service call /twin/step twin_msgs/srv/Step '{samples: 10}'\n  \
ros2 service call /twin/set_running std_srvs/srv/SetBool '{data: true}'"
    )]
    Node(NodeArgs),
    /// Plot a bag: force on the head, arm compression and bus velocity against time
    #[command(
        after_help = "Examples:\n  twin plot out/bennu-nightingale.mcap --out fig.png\n  \
twin plot tests/fixtures/foreign_mcap_ros2.mcap --out foreign.png   # bags from other tools work too"
    )]
    Plot(PlotArgs),
    /// Infer the regolith (P, phi, sigma_c) from a touchdown bag, with honest uncertainty
    #[command(
        long_about = "Bayesian inversion of touchdown telemetry. Reads whichever of /spacecraft/odom \
(bus velocity), /spacecraft/imu (specific force), /tag/arm_state (compression) and /tag/wrench \
(head force) the bag holds, takes the lander from /robot_description and the site from \
/twin/scenario when present (else --urdf, --scenario and the flags), detects first contact and \
the approach speed, and samples the posterior of packing fraction P, friction angle phi and \
cohesion sigma_c with the reduced-order touchdown model (the same code as `twin run`) as the \
forward model. Reports medians and 90% intervals, the drag product tan(phi) P rho_g, \
correlations, what the data do and do not constrain, the regime, and sampler diagnostics.",
        after_help = "Examples:\n  \
twin replay bags/tag.mcap\n  \
twin replay bags/tag.mcap --json --plot out/tag-posterior.png\n  \
twin replay out/cohesive.mcap --cohesion-prior point-mass --seed 7\n  \
twin replay flight.mcap --urdf urdf/osiris_rex.urdf --grain-density 2400 --gravity 6.3e-5\n  \
twin replay flight.mcap --noise velocity=1e-3,accel=2e-3,compression=1e-3\n  \
twin replay bags/tag.mcap --every 1 --plot out/tag.png   # and out/tag-progressive.png\n  \
twin replay bags/tag.mcap --publish --localhost-only     # the estimate as a latched ROS 2 message\n  \
twin replay bags/tag.mcap --play --clock --localhost-only   # the bag on ROS 2 again (no inversion)\n\n\
Live, during the touchdown: `twin estimate` (a ROS 2 node), beside the flight software, \
`twin node` or `twin replay BAG --play`."
    )]
    Replay(ReplayArgs),
    /// A ROS 2 node that estimates the regolith live during a touchdown
    #[command(
        long_about = "The regolith estimate while the touchdown happens. A ROS 2 node \
(/tag/regolith_estimator) subscribing /spacecraft/odom, /spacecraft/imu, /tag/arm_state, \
/tag/wrench (when present), /robot_description (the lander, transient local) and /twin/reset \
(start over). It finds first contact as `twin replay` does and from then on publishes \
twin_msgs/msg/RegolithEstimate on /twin/regolith_estimate (reliable, transient local) every \
--every seconds of telemetry: the posterior of the data so far (median and 5-95% of P, phi, \
sigma_c and the drag product tan(phi) P rho_g, the regime, what the data constrain, the \
sampler's diagnostics, the latency). A live tick samples with a smaller budget and a \
deadline, so it is ready within about a second of its data; a tick that comes due while the \
last is still being made is skipped. When the telemetry stops (--idle seconds without a \
message after contact) it publishes the final estimate, with `twin replay`'s budget: \
`twin replay` of the --record bag (with the same site and sampler flags) gives the same \
numbers. Site and lander: as `twin replay` without a bag scenario (--scenario, --urdf, the \
received /robot_description, the flags). The DDS domain is ROS_DOMAIN_ID (default 0).",
        after_help = "Examples:\n  \
twin estimate --localhost-only                    # beside `twin node --localhost-only`\n  \
twin estimate --record out/estimate.mcap --exit-after-final --json > out/estimate.json\n  \
twin replay out/estimate.mcap                     # the final estimate again, from the bag\n  \
twin estimate --scenario scenarios/tag_flight.toml --every 0.5 --grain-density 2400"
    )]
    Estimate(EstimateArgs),
    /// Validate the models against reference data
    #[command(subcommand)]
    Validate(ValidateCommand),
    /// Inspect bags
    #[command(subcommand)]
    Bag(BagCommand),
    /// Benchmarks that print figures (speed, memory, physics checks)
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Bulk calibration: measure bulk properties of grain parameters on beds
    #[command(subcommand)]
    Calibrate(calibrate::CalibrateCommand),
    /// Build regolith beds (settled, porous at a target P, cohesive) and inspect them
    #[command(subcommand)]
    Bed(BedCommand),
    /// Check scenario files without running them (exit 2 on the first bad one)
    #[command(after_help = "Example:\n  twin check scenarios/*.toml scenarios/lab/*.toml")]
    Check(CheckArgs),
}

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Scenario file (TOML); default: the embedded scenarios/bennu_nightingale.toml
    pub scenario: Option<PathBuf>,
    /// Bag to write [default: out/<scenario name>.mcap]
    #[arg(long, short)]
    pub out: Option<PathBuf>,
    /// Print the summary as one JSON object on stdout
    #[arg(long)]
    pub json: bool,
    /// Also write every sample as CSV (shortest round-trip floats)
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Figure to write [default: the bag's path with .png]
    #[arg(long, value_name = "FIG.png")]
    pub plot: Option<PathBuf>,
    /// Do not write a figure
    #[arg(long, conflicts_with = "plot")]
    pub no_plot: bool,
    /// Simulated seconds per wall-clock second (0 = as fast as possible)
    #[arg(long, value_name = "X", default_value_t = 0.0)]
    pub real_time_factor: f64,
    /// DEM runs: write VTK snapshots (grains_NNNNN.vtp, head_NNNNN.vtp) for ParaView into DIR
    #[arg(long, value_name = "DIR")]
    pub vtp: Option<PathBuf>,
    /// Simulated seconds between snapshots
    #[arg(long, value_name = "S", default_value_t = 0.1, requires = "vtp")]
    pub vtp_every: f64,
    /// Replace a scenario key before running (TOML value; repeatable), e.g. --set approach.speed_mps=0.2
    #[arg(long, value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Write the run's whole state to FILE every --checkpoint-every (wall clock) and on
    /// Ctrl-C or SIGTERM, to go on later with --resume FILE
    #[arg(long, value_name = "FILE")]
    pub checkpoint: Option<PathBuf>,
    /// Wall time between checkpoints: 90s, 10m, 1h or seconds [default: 10m]
    #[arg(long, value_name = "DURATION", value_parser = run::parse_duration)]
    pub checkpoint_every: Option<std::time::Duration>,
    /// Go on with the run a checkpoint holds (its scenario, --set and bag); ends with the
    /// same summary and the same bag messages as the run would have uninterrupted
    #[arg(long, value_name = "FILE", conflicts_with_all = ["scenario", "set", "out"])]
    pub resume: Option<PathBuf>,
    /// Stop at the first output sample at or after this simulated time, s, writing the
    /// checkpoint there (as SIGTERM would; exit 130): a run cut into parts on purpose
    #[arg(long, value_name = "S")]
    pub stop_at: Option<f64>,
}

#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepCmd {
    #[command(subcommand)]
    pub action: Option<SweepAction>,
    #[command(flatten)]
    pub args: SweepArgs,
}

#[derive(Subcommand, Debug)]
pub enum SweepAction {
    /// Run the cases of a sweep directory that are not done, here, one after another; then its
    /// table (what each Slurm task of `twin sweep --slurm` runs for its case)
    Run(SweepRunArgs),
    /// Build a sweep directory's table, fit and figure from its finished cases, and say which are
    /// missing or failed and why (from their logs); --resubmit sends only those to Slurm again
    Collect(SweepCollectArgs),
}

#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// Scenario file (TOML)
    #[arg(required = true)]
    pub scenario: Option<PathBuf>,
    /// KEY=V1,V2,...: a dotted scenario key and its values (TOML syntax; repeat to zip keys)
    #[arg(long, value_name = "KEY=V1,V2,...", required = true)]
    pub set: Vec<String>,
    /// Fit peak force = a x^b against the first key's values
    #[arg(long)]
    pub fit: bool,
    /// Overlay the runs (force, compression, bus velocity against time) in this figure too
    #[arg(long, value_name = "FIG.png")]
    pub plot: Option<PathBuf>,
    /// The sweep's directory: its cases, bags, table, figure [default: out/sweep-<scenario name>]
    #[arg(long, value_name = "DIR")]
    pub out_dir: Option<PathBuf>,
    /// Print the summaries (and the fit) as one JSON object on stdout
    #[arg(long)]
    pub json: bool,
    /// Run every case again, even those done (their records and checkpoints are set aside)
    #[arg(long, conflicts_with = "slurm")]
    pub fresh: bool,
    /// Write the sweep to DIR and a Slurm job array (one task per case not done) to
    /// DIR/sweep.sbatch, and submit it with sbatch (see --dry-run); then `twin sweep collect DIR`
    #[arg(long, value_name = "DIR", conflicts_with = "out_dir")]
    pub slurm: Option<PathBuf>,
    #[command(flatten)]
    pub job: SlurmArgs,
}

#[derive(clap::Args, Debug)]
pub struct SweepRunArgs {
    /// The sweep's directory (written by `twin sweep ... --slurm DIR` or --out-dir DIR)
    pub dir: PathBuf,
    /// Cases to run: numbers and ranges, e.g. 1,3-4 [default: all]
    #[arg(long, value_name = "LIST")]
    pub cases: Option<crate::study::Ids>,
    /// Print the table as one JSON object on stdout
    #[arg(long)]
    pub json: bool,
    /// Run the cases but write no table (what each Slurm task does)
    #[arg(long, hide = true)]
    pub no_table: bool,
}

#[derive(clap::Args, Debug)]
pub struct SweepCollectArgs {
    /// The sweep's directory
    pub dir: PathBuf,
    /// Print the table as one JSON object on stdout
    #[arg(long)]
    pub json: bool,
    /// Submit the missing and failed cases again (the job's stored settings, unless given)
    #[arg(long)]
    pub resubmit: bool,
    #[command(flatten)]
    pub job: SlurmArgs,
}

/// The settings of a Slurm job array (`--slurm`; `twin sweep collect --resubmit`).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct SlurmArgs {
    /// With --slurm: write the script, do not submit it
    #[arg(long)]
    pub dry_run: bool,
    /// With --slurm: the partition (#SBATCH --partition)
    #[arg(long)]
    pub partition: Option<String>,
    /// With --slurm: each task's time limit (#SBATCH --time) [default: 12:00:00]; SIGTERM comes
    /// 2 minutes before it, and the case checkpoints and is requeued
    #[arg(long)]
    pub time: Option<String>,
    /// With --slurm: cores per task (the case's threads) [default: 2]
    #[arg(long)]
    pub cpus_per_task: Option<usize>,
    /// With --slurm: at most this many tasks at once (#SBATCH --array=...%K)
    #[arg(long)]
    pub throttle: Option<usize>,
}

/// A campaign of `twin study`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum CampaignArg {
    /// the friction-calibration rows on the settled bed
    Friction,
    /// porous beds across packing, density, friction and speed
    Packing,
    /// the cohesive bed across its grain-grain cohesive strength sigma_c
    Cohesion,
}

#[derive(clap::Args, Debug)]
pub struct StudyArgs {
    /// The campaign
    #[arg(value_enum)]
    pub campaign: CampaignArg,
    /// Rows to run: numbers and ranges, e.g. 1,3,5-8 [default: all]
    #[arg(long, value_name = "LIST")]
    pub rows: Option<crate::study::Ids>,
    /// The base scenario the rows override [default: the campaign's study scenario in scenarios/]
    #[arg(long, value_name = "SCENARIO")]
    pub scenario: Option<PathBuf>,
    /// Touch down on this bed instead of the base scenario's (friction, cohesion): the bed's
    /// keys of [regolith] (its file, [regolith.build], packing and typical grain) from the study
    /// scenario built on it (found beside the base scenario, else under the current directory),
    /// the bed built on first use as `twin bed build --preset PRESET` would; the grains (k_n
    /// too) and gravity stay the campaign's; DIR then defaults to docs/study/CAMPAIGN-PRESET
    /// (docs/study/CAMPAIGN on the campaign's own bed)
    #[arg(long, value_name = "PRESET", value_enum)]
    pub bed: Option<BedPresetArg>,
    /// Where the runs, table and figure go [default: docs/study/CAMPAIGN]
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Run the selected rows even when done, and say whether the outputs repeat to the bit
    #[arg(long)]
    pub rerun: bool,
    /// Print the rows (state and command) and run nothing
    #[arg(long)]
    pub list: bool,
    /// Print the campaign table (and fits) as one JSON object on stdout
    #[arg(long)]
    pub json: bool,
    /// Write a Slurm job array (one task per selected row not yet done) to DIR/slurm/study.sbatch
    /// and submit it with sbatch (see --dry-run); collect with --collect when it is done
    #[arg(long)]
    pub slurm: bool,
    #[command(flatten)]
    pub job: SlurmArgs,
    /// cohesion: the side of the tensile test's cube when the campaign calibrates its bed, m
    /// [default: 10 mean grain diameters]; a kept calibration (DIR/calibration.json) is reused
    /// unless this differs from its own
    #[arg(long, value_name = "M")]
    pub side: Option<f64>,
    /// Run nothing: build the table, fits and figure from the finished rows and say which are
    /// missing (with the last line of their Slurm log)
    #[arg(long, conflicts_with_all = ["slurm", "rerun", "list"])]
    pub collect: bool,
    /// Run the rows but write no table (what each Slurm task does; --collect writes it)
    #[arg(long, hide = true)]
    pub no_table: bool,
}

#[derive(clap::Args, Debug)]
pub struct NodeArgs {
    /// Scenario file (TOML); default: the embedded scenarios/bennu_nightingale.toml
    pub scenario: Option<PathBuf>,
    /// Record the session (every published sample and the accepted commands) to this MCAP bag
    #[arg(long, value_name = "BAG")]
    pub record: Option<PathBuf>,
    /// Replace a scenario key before starting (TOML value; repeatable), e.g. --set dem.grains_hz=20
    #[arg(long, value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Publishing rate, Hz [default: the scenario's output rate_hz]
    #[arg(long, value_name = "HZ")]
    pub rate: Option<f64>,
    /// Simulated seconds per wall-clock second (1 = wall clock, 0 = as fast as possible)
    #[arg(long, value_name = "X", default_value_t = 1.0)]
    pub real_time_factor: f64,
    /// Announce and listen on 127.0.0.1 only (development machines)
    #[arg(long)]
    pub localhost_only: bool,
    /// Exit after this much simulated time, s [default: run until Ctrl-C]
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Start paused: simulation time moves only through the lockstep services
    /// (/twin/set_running, /twin/step, /twin/run_until)
    #[arg(long)]
    pub paused: bool,
    /// Print the session report as one JSON object on stdout
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::Args, Debug)]
pub struct PlotArgs {
    /// Bag to plot (any rosbag2-style MCAP with /tag/wrench, /tag/arm_state or /spacecraft/odom)
    pub bag: PathBuf,
    /// Figure to write
    #[arg(long, short, value_name = "FIG.png")]
    pub out: PathBuf,
}

#[derive(clap::Args, Debug)]
pub struct ReplayArgs {
    /// Bag to invert (any rosbag2-style MCAP)
    pub bag: PathBuf,
    /// Print the result as one JSON object on stdout
    #[arg(long)]
    pub json: bool,
    /// Write a figure: data against the posterior predictive, and a corner plot
    #[arg(long, value_name = "FIG.png")]
    pub plot: Option<PathBuf>,
    /// Also estimate from the data up to every S seconds of bag time, as a live estimator
    /// would have (4800 samples each, at most 9600, burn-in 150): a line per tick, `progressive`
    /// in --json, and with --plot a second figure FIG-progressive.png of the intervals narrowing
    #[arg(long, value_name = "S")]
    pub every: Option<f64>,
    /// Publish the estimate on /twin/regolith_estimate (twin_msgs/msg/RegolithEstimate,
    /// reliable, transient local) after printing it, and hold it for late readers until Ctrl-C
    #[arg(long)]
    pub publish: bool,
    /// Do not invert: publish the bag's topics again in time, with their recorded types and
    /// QoS, as `ros2 bag play` does (e.g. for `twin estimate`)
    #[arg(long, conflicts_with_all = ["publish", "every", "plot"])]
    pub play: bool,
    /// --play: bag seconds per wall second
    #[arg(long, value_name = "X", default_value_t = 1.0, requires = "play")]
    pub rate: f64,
    /// --play: start again at the end, until Ctrl-C
    #[arg(long = "loop", requires = "play")]
    pub looped: bool,
    /// --play: publish /clock (rosgraph_msgs/Clock) from the bag's times instead of playing a recorded /clock
    #[arg(long, requires = "play")]
    pub clock: bool,
    /// --play: wall seconds between creating the publishers and the first message (discovery)
    #[arg(long, value_name = "S", default_value_t = 1.0, requires = "play")]
    pub delay: f64,
    /// --play, --publish: announce and listen on 127.0.0.1 only
    #[arg(long)]
    pub localhost_only: bool,
    #[command(flatten)]
    pub site: SiteArgs,
    #[command(flatten)]
    pub inversion: InversionArgs,
}

#[derive(clap::Args, Debug)]
pub struct EstimateArgs {
    /// Seconds of telemetry between live estimates
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub every: f64,
    /// Keep each topic at most this often, Hz (faster telemetry is thinned before the inversion)
    #[arg(long, value_name = "HZ", default_value_t = 100.0)]
    pub max_rate: f64,
    /// After contact, wall seconds without telemetry before the final estimate
    #[arg(long, value_name = "S", default_value_t = 2.0)]
    pub idle: f64,
    /// A live tick's wall-clock budget, s: no production block starts after it
    #[arg(long, value_name = "S", default_value_t = 0.6)]
    pub tick_deadline: f64,
    /// Exit once the final estimate is published
    #[arg(long)]
    pub exit_after_final: bool,
    /// Exit after this many wall-clock seconds [default: run until Ctrl-C]
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Record the telemetry used (after thinning), /robot_description and every estimate to this MCAP bag
    #[arg(long, value_name = "BAG")]
    pub record: Option<PathBuf>,
    /// Announce and listen on 127.0.0.1 only (development machines)
    #[arg(long)]
    pub localhost_only: bool,
    /// Print the session report (every estimate, latencies) as one JSON object on stdout
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub site: SiteArgs,
    #[command(flatten)]
    pub inversion: InversionArgs,
}

/// What is known about the site and the lander (`twin replay`, `twin estimate`).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct SiteArgs {
    /// Site and lander from this scenario file (instead of the bag's /twin/scenario); its regolith is ignored
    #[arg(long, value_name = "SCENARIO")]
    pub scenario: Option<PathBuf>,
    /// Lander URDF (instead of the bag's /robot_description)
    #[arg(long, value_name = "URDF")]
    pub urdf: Option<PathBuf>,
    /// Grain density rho_g, kg/m^3 [default: the bag's scenario, else 2000]
    #[arg(long, value_name = "X")]
    pub grain_density: Option<f64>,
    /// Surface gravity, m/s^2 [default: the bag's scenario, else 7e-5 (Bennu)]
    #[arg(long, value_name = "G")]
    pub gravity: Option<f64>,
}

/// How to sample the posterior (`twin replay`, `twin estimate`).
#[derive(clap::Args, Debug, Clone)]
pub struct InversionArgs {
    /// Seed of the sampler (same seed, same answer)
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Posterior samples to keep (walkers x production steps)
    #[arg(long, default_value_t = 14400)]
    pub samples: usize,
    /// Most posterior samples (walkers x steps) the production chain may run to: after --samples
    /// it goes on in blocks of half that until every parameter has split R-hat <= 1.01 and
    /// at least 400 effective samples, or it reaches this cap (then it says so)
    #[arg(long, default_value_t = 36000)]
    pub max_samples: usize,
    /// Ensemble walkers (even, at least 10)
    #[arg(long, default_value_t = 24)]
    pub walkers: usize,
    /// Burn-in steps
    #[arg(long, default_value_t = 300)]
    pub burn_in: usize,
    /// Threads for the model evaluations (the result does not depend on it) [default: all cores, at most 8]
    #[arg(long)]
    pub threads: Option<usize>,
    /// Prior on P: uniform LO,HI
    #[arg(long, value_name = "LO,HI", default_value = "0.1,0.74", value_parser = replay::packing_bounds)]
    pub packing_prior: replay::Bounds,
    /// Prior on phi: uniform LO,HI degrees
    #[arg(long, value_name = "LO,HI", default_value = "15,50", value_parser = replay::friction_bounds)]
    pub friction_prior: replay::Bounds,
    /// Prior on sigma_c. point-mass (default): log-uniform on the range plus a point mass at
    /// sigma_c = 0 of --point-mass-weight, so a dry bed is a possible answer; log-uniform: the
    /// range alone (sigma_c >= LO); uniform: uniform on [0, HI]
    #[arg(long, value_enum, default_value = "point-mass")]
    pub cohesion_prior: CohesionPriorArg,
    /// Range of sigma_c, Pa
    #[arg(long, value_name = "LO,HI", default_value = "0.1,1000")]
    pub cohesion_range: replay::Bounds,
    /// Prior probability of sigma_c = 0 with --cohesion-prior point-mass
    #[arg(long, value_name = "W", default_value_t = 0.5)]
    pub point_mass_weight: f64,
    /// Sensor noise (1 sigma) instead of estimating it: velocity=M/S,accel=M/S2,compression=M,force=N
    #[arg(long, value_name = "CH=SIGMA,...")]
    pub noise: Option<replay::NoiseArg>,
    /// Step of the forward model, s
    #[arg(long, value_name = "S", default_value_t = crate::invert::forward::DEFAULT_DT)]
    pub dt: f64,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum CohesionPriorArg {
    LogUniform,
    PointMass,
    Uniform,
}

#[derive(Subcommand, Debug)]
pub enum ValidateCommand {
    /// Compare U2003, KD2013 and the DEM codes with the lab impacts; the grain-size fit
    #[command(
        after_help = "Examples:\n  twin validate laws\n  twin validate laws --plot out/lab.png --json"
    )]
    Laws(LawsArgs),
}

#[derive(clap::Args, Debug)]
pub struct LawsArgs {
    /// Write the depth comparison figure (like the study's Fig. 1)
    #[arg(long, value_name = "FIG.png")]
    pub plot: Option<PathBuf>,
    /// Print the statistics as JSON
    #[arg(long)]
    pub json: bool,
    /// Use these tables instead of the embedded copies (lab-impacts.csv, then materials.csv)
    #[arg(long, num_args = 2, value_names = ["LAB_IMPACTS", "MATERIALS"])]
    pub data: Option<Vec<PathBuf>>,
}

#[derive(Subcommand, Debug)]
pub enum BagCommand {
    /// Topics, types and counts of a bag, what the twin can use from it, and any damage
    #[command(after_help = "Example:\n  twin bag info out/bennu-nightingale.mcap")]
    Info(BagInfoArgs),
    /// Compare two bags message by message (topic, sequence, times, bytes); exit 1 if they differ
    #[command(
        after_help = "Example:\n  twin bag diff out/run.mcap out/resumed.mcap   # a resumed run against the uninterrupted one"
    )]
    Diff(BagDiffArgs),
}

#[derive(clap::Args, Debug)]
pub struct BagDiffArgs {
    pub a: PathBuf,
    pub b: PathBuf,
}

#[derive(clap::Args, Debug)]
pub struct BagInfoArgs {
    pub bag: PathBuf,
    /// Print as JSON
    #[arg(long)]
    pub json: bool,
}

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// The impact bench of shared/bench/: a 0.15 m sphere at 0.1 m/s into a settled bed,
    /// the same law, bed and steps as the LAMMPS and LIGGGHTS runs measured there
    #[command(after_help = "Examples:\n  \
twin bench impact --bed ../shared/bench/bed_20k.data                 # 10 000 steps, all cores\n  \
twin bench impact --bed ../shared/bench/bed_100k.data --threads 2 --json\n  \
twin bench impact --bed ../shared/bench/bed_20k.data --steps 1000 --threads 1 --vtk out/vtk\n  \
twin bench impact --bed ../shared/bench/bed_20k.data --threads 2 --peers ../shared/bench/peers   # + LIGGGHTS, LAMMPS now")]
    Impact(BenchImpactArgs),
    /// A DEM touchdown scenario for N steps from first contact: particle-steps/s and
    /// where the time goes (start-up and the approach apart)
    #[command(after_help = "Examples:\n  \
twin bench touchdown                                          # scenarios/dem_friction_high.toml, 2000 steps\n  \
twin bench touchdown scenarios/dem_quick.toml --steps 5000 --threads 2 --json\n  \
twin bench touchdown --set lander.urdf=../urdf/osiris_rex_closed.urdf   # the closed head\n  \
twin bench touchdown scenarios/study_friction_high.toml --peers ../shared/bench/peers   # + LIGGGHTS, LAMMPS on the 100k bench\n  \
twin bench touchdown --from docs/study/friction/runs/23.ckpt --steps 1000   # from where a checkpointed run stood\n  \
twin bench touchdown --from docs/study/friction/runs/23.ckpt --rest 1e-5 --far 0.2   # the same with grains at rest and a rigid far field")]
    Touchdown(BenchTouchdownArgs),
    /// A DEM touchdown as pairs of runs, every grain integrated and with grains at rest
    /// let be ([dem.rest]): peak force, depth at 1 s, max compression of both ensembles,
    /// and the speed-up
    #[command(after_help = "Examples:\n  \
twin bench rest                                               # scenarios/dem_quick.toml, 1e-5 m/s, 100 steps, 3 pairs\n  \
twin bench rest scenarios/dem_friction_high.toml --set duration_s=1.5 --json\n  \
twin bench rest --far 0.1                                     # grains at rest with a rigid far field beyond 10 cm of the head\n  \
twin bench rest scenarios/study_friction_high.toml --ensemble 1   # hours on 2 cores")]
    Rest(BenchRestArgs),
}

#[derive(clap::Args, Debug)]
pub struct BenchRestArgs {
    /// DEM touchdown scenario (without [dem.rest]: the bench adds it)
    #[arg(default_value = "scenarios/dem_quick.toml")]
    pub scenario: PathBuf,
    /// A grain is calm under this speed (and spin times radius), m/s
    #[arg(long, default_value_t = 1e-5)]
    pub speed: f64,
    /// Calm steps in a row before a grain comes to rest
    #[arg(long, default_value_t = 100)]
    pub steps: u32,
    /// A rigid far field in the runs at rest ([dem.rest] far_m): grains nearer
    /// than this to the head never at rest, grains farther held at rest whatever
    /// their load, m
    #[arg(long, value_name = "M")]
    pub far: Option<f64>,
    /// Pairs of runs, each with the head started 1 nm higher than the last (the
    /// touchdown's own spread under a rounding-size change)
    #[arg(long, default_value_t = 3)]
    pub ensemble: usize,
    /// Threads [default: all cores]
    #[arg(long)]
    pub threads: Option<usize>,
    /// KEY=VALUE: replace a scenario key first (as `twin run --set`), in both runs
    #[arg(long, value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Print one JSON object
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::Args, Debug)]
pub struct BenchTouchdownArgs {
    /// DEM touchdown scenario
    #[arg(default_value = "scenarios/dem_friction_high.toml")]
    pub scenario: PathBuf,
    /// Steps from first contact (or from --from's state, once in contact)
    #[arg(long, default_value_t = 2000)]
    pub steps: u64,
    /// Threads [default: all cores]
    #[arg(long)]
    pub threads: Option<usize>,
    /// KEY=VALUE: replace a scenario key first (as `twin run --set`)
    #[arg(long, value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Print one JSON object
    #[arg(long)]
    pub json: bool,
    /// After the touchdown, run the peers' impact inputs in DIR (as in
    /// shared/bench/peers) on --peers-bed with as many MPI ranks as threads, and print
    /// the touchdown's particle-steps/s over theirs: a ratio measured in the same hour
    /// (needs mpirun and `liggghts` / `lmp` on PATH; a code not found is skipped)
    #[arg(long, value_name = "DIR")]
    pub peers: Option<PathBuf>,
    /// The peers' bed [default: DIR/../bed_100k.data, the shared 100k bench], with its
    /// BED.vars; 5000 steps above 50 000 grains, else 10 000, as the peers ran
    #[arg(long, value_name = "BED", requires = "peers")]
    pub peers_bed: Option<PathBuf>,
    /// Start from a `twin run --checkpoint` file instead of first contact: the
    /// N steps from where that run stood (its scenario file and --set are the
    /// checkpoint's; one written by another build is read all the same, for a
    /// speed taken from its state)
    #[arg(long, value_name = "CKPT", conflicts_with_all = ["set", "scenario"])]
    pub from: Option<PathBuf>,
    /// Grains at rest for the timed steps ([dem.rest] speed_mps, m/s), put on
    /// from contact or from --from's state (every grain awake then), whatever
    /// the scenario says
    #[arg(long, value_name = "M/S")]
    pub rest: Option<f64>,
    /// With --rest: calm steps in a row before a grain comes to rest
    #[arg(long, default_value_t = 100, requires = "rest")]
    pub rest_steps: u32,
    /// With --rest: a rigid far field ([dem.rest] far_m): grains nearer than
    /// this to the head never at rest, grains farther held at rest whatever
    /// their load
    #[arg(long, value_name = "M", requires = "rest")]
    pub far: Option<f64>,
    /// Another Verlet skin for the timed steps, m [default: the world's, 0.3 of
    /// the smallest radius]: a speed setting (the same contacts)
    #[arg(long, value_name = "M")]
    pub skin: Option<f64>,
}

#[derive(clap::Args, Debug)]
pub struct BenchImpactArgs {
    /// Bed in LAMMPS data format (atom_style sphere: id type diameter density x y z)
    #[arg(long)]
    pub bed: PathBuf,
    /// Side file with L, xc, yc, zc [default: BED.vars]
    #[arg(long)]
    pub vars: Option<PathBuf>,
    /// Steps [default: 10000, or 5000 above 50 000 grains, as the peers ran]
    #[arg(long)]
    pub steps: Option<u64>,
    /// Threads [default: all cores]
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print one JSON object
    #[arg(long)]
    pub json: bool,
    /// Verlet skin, m (a speed setting; the peers use 0.003)
    #[arg(long, default_value_t = 0.003)]
    pub skin: f64,
    /// Print step, kinetic energy, contacts per particle and impactor force every N steps
    /// (the peers' thermo columns), to stderr
    #[arg(long, value_name = "N")]
    pub thermo: Option<u64>,
    /// Write .vtp snapshots of the grains (ParaView) into this directory: at the end,
    /// and every --vtk-every steps
    #[arg(long, value_name = "DIR")]
    pub vtk: Option<PathBuf>,
    /// Snapshot interval in steps (with --vtk)
    #[arg(long, value_name = "N", requires = "vtk")]
    pub vtk_every: Option<u64>,
    /// After the twin, run the peers' inputs in DIR (DIR/liggghts/in.impact,
    /// DIR/lammps/in.impact, as in shared/bench/) on the same bed and steps with as
    /// many MPI ranks as threads, back to back, and print the ratios (needs mpirun and
    /// `liggghts` / `lmp` on PATH; a code not found is skipped with a note)
    #[arg(long, value_name = "DIR")]
    pub peers: Option<PathBuf>,
}

#[derive(Subcommand, Debug)]
pub enum BedCommand {
    /// Build a bed and save it (LAMMPS data, atom_style sphere, with the spec and
    /// measurements in its header); an up-to-date file is left alone
    #[command(
        long_about = "Build a regolith bed from a spec: the [regolith.build] table of SCENARIO if \
given (written to its [regolith] bed path), else the defaults of --kind, with the flags on top. \
settled: power-law grains (r^-2.5, 0.5-1.5 cm) inserted at random in a cylinder (r 0.3 m), \
settled under 2 m/s^2 with background damping, unloaded slowly to Bennu's 7e-5 m/s^2 and \
relaxed undamped until every grain is slower than 1e-4 m/s. porous: zero gravity, grown to the \
target packing fraction in a 0.6 x 0.6 x 0.4 m box by attaching grains to the loosest one \
(Ringl et al. 2012). cohesive: frictionless settling to random close packing (P ~ 0.64). \
[regolith.build] deposit = \"drop\" puts the grains in by a geometric drop and roll, each \
resting on three others, so the DEM only relaxes the pile (the presets do; deposit = \"level\" \
aims each grain at the lowest of 4 spots, for a level surface); container = \"bowl\" \
settles them in a hemispherical bowl of radius_m. The presets are the study's beds. \
Same spec and seed, same file, byte for byte. If the output exists with the same spec nothing \
is built; with another spec it is an error unless --force.",
        after_help = "Examples:\n  \
twin bed build                                   # beds/settled.bed, 25 000 grains (minutes)\n  \
twin bed build --kind porous --packing 0.2       # beds/porous-p0.2.bed\n  \
twin bed build --kind cohesive --out beds/dense.bed --json\n  \
twin bed build my_site.toml                      # its [regolith.build], to its [regolith] bed\n  \
twin bed build --kind settled --count 2000 --seed 7 --force\n  \
twin bed build --preset study-porous --packing 0.4    # beds/study-porous-p0.4.bed (~245 000 grains)\n  \
twin bed build --preset study-settled            # beds/study-settled.bed, 150 000 grains (~15 min)\n  \
twin bed build --preset study-cohesive --count 20000  # beds/study-cohesive-n20000.bed, a small trial"
    )]
    Build(BedBuildArgs),
    /// Count, packing per layer, coordination number, homogeneity and size histogram of a bed
    #[command(after_help = "Examples:\n  \
twin bed info beds/settled.bed\n  \
twin bed info beds/porous.bed --json\n  \
twin bed info beds/settled.bed --layer 0.01 --plot out/bed.png")]
    Info(BedInfoArgs),
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum BedPresetArg {
    /// the study's porous box: 160 x 160 x 100 cm, r = 1 cm, P from --packing (default 0.30), zero g
    StudyPorous,
    /// the study's settled bed: 60 cm radius, 150 000 grains of 0.5-1.5 cm, Bennu gravity, P ~0.61
    StudySettled,
    /// the study's cohesive bed: 90 cm bowl, 210 000 grains of 0.8-1.2 cm diameter, 1 micro-g, P ~0.64
    StudyCohesive,
}

impl From<BedPresetArg> for crate::regolith::bed::BedPreset {
    fn from(p: BedPresetArg) -> Self {
        use crate::regolith::bed::BedPreset;
        match p {
            BedPresetArg::StudyPorous => BedPreset::StudyPorous,
            BedPresetArg::StudySettled => BedPreset::StudySettled,
            BedPresetArg::StudyCohesive => BedPreset::StudyCohesive,
        }
    }
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum BedKindArg {
    Settled,
    Porous,
    Cohesive,
}

#[derive(clap::Args, Debug)]
pub struct BedBuildArgs {
    /// Scenario whose [regolith.build] table is the spec (and [regolith] bed the output)
    pub scenario: Option<PathBuf>,
    /// Kind of bed [default: the scenario's, else settled]
    #[arg(long, value_enum)]
    pub kind: Option<BedKindArg>,
    /// One of the study's beds (physics.md 4); --packing, --seed and --count still apply
    #[arg(long, value_enum, conflicts_with_all = ["kind", "scenario"])]
    pub preset: Option<BedPresetArg>,
    /// Grains (settled, cohesive; for porous a cap)
    #[arg(long, value_name = "N")]
    pub count: Option<usize>,
    /// Seed of every random choice
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Target packing fraction of a porous bed (0.15 to 0.40)
    #[arg(long, value_name = "P")]
    pub packing: Option<f64>,
    /// Bed file to write [default: the scenario's [regolith] bed, else beds/<kind>[-...].bed]
    #[arg(long, short, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Rebuild and overwrite even if the file exists
    #[arg(long)]
    pub force: bool,
    /// Print one JSON object on stdout (no progress lines)
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::Args, Debug)]
pub struct BedInfoArgs {
    pub bed: PathBuf,
    /// Print one JSON object
    #[arg(long)]
    pub json: bool,
    /// Figure: packing by layer and the size histogram
    #[arg(long, value_name = "FIG.png")]
    pub plot: Option<PathBuf>,
    /// Layer thickness, m [default: 2 r_max]
    #[arg(long, value_name = "M")]
    pub layer: Option<f64>,
    /// Contact tolerance: touching when the gap is below TOL (r_i + r_j)
    #[arg(long, value_name = "TOL", default_value_t = crate::regolith::bed::DEFAULT_CONTACT_TOL)]
    pub tol: f64,
}

#[derive(clap::Args, Debug)]
pub struct CheckArgs {
    #[arg(required = true)]
    pub scenarios: Vec<PathBuf>,
}

/// A scenario file with `KEY=VALUE` overrides read as `twin run FILE --set
/// KEY=VALUE` reads them (for the diagnostic examples).
pub fn scenario_with_sets(
    path: &std::path::Path,
    set: &[String],
) -> anyhow::Result<crate::scenario::Scenario> {
    let o = run::overrides(set).map_err(|f| f.error)?;
    Ok(crate::scenario::Scenario::from_file_with(path, &o)?)
}

/// A failure with its exit code.
#[derive(Debug)]
pub struct Failure {
    pub code: i32,
    pub error: anyhow::Error,
}

impl Failure {
    /// Bad input: exit 2.
    pub fn input(e: impl Into<anyhow::Error>) -> Self {
        Failure {
            code: 2,
            error: e.into(),
        }
    }
    /// Runtime failure: exit 1.
    pub fn runtime(e: impl Into<anyhow::Error>) -> Self {
        Failure {
            code: 1,
            error: e.into(),
        }
    }
    /// Bad input when the error says so (`is_input`), else a runtime failure.
    pub fn classed(input: bool, e: impl Into<anyhow::Error>) -> Self {
        if input {
            Failure::input(e)
        } else {
            Failure::runtime(e)
        }
    }
}

pub type Outcome = Result<i32, Failure>;

/// `--real-time-factor` must be a finite number >= 0 (0: as fast as possible).
fn check_real_time_factor(x: f64) -> Result<(), Failure> {
    if x >= 0.0 && x.is_finite() {
        Ok(())
    } else {
        Err(Failure::input(anyhow::anyhow!(
            "--real-time-factor must be >= 0 (got {x})"
        )))
    }
}

/// Whether a panic is Rust's print macros finding stdout closed (`twin ...
/// | head`): the process then ends as a tool killed by SIGPIPE would, with
/// nothing said (see `main.rs`).
pub fn is_broken_pipe(payload: &(dyn std::any::Any + Send)) -> bool {
    let msg = payload
        .downcast_ref::<String>()
        .map(String::as_str)
        .or_else(|| payload.downcast_ref::<&str>().copied());
    msg.is_some_and(|m| m.starts_with("failed printing to stdout") && m.contains("Broken pipe"))
}

/// Parse arguments, run, and return the exit code.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { 2 } else { 0 };
        }
    };
    // a Slurm task's threads: the cores it was given (unless set outright)
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        if let Some(n) = std::env::var("SLURM_CPUS_PER_TASK")
            .ok()
            .and_then(|v| v.trim().parse::<usize>().ok())
            .filter(|n| *n > 0)
        {
            let _ = rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build_global();
        }
    }
    let r = match cli.command {
        Command::Run(a) => run::run(a),
        Command::Sweep(a) => sweep::sweep(a),
        Command::Study(a) => study::study(a),
        Command::Node(a) => node::node(a),
        Command::Plot(a) => plot::plot(a),
        Command::Replay(a) => replay::replay(a),
        Command::Estimate(a) => estimate::estimate(a),
        Command::Validate(ValidateCommand::Laws(a)) => validate::laws(a),
        Command::Bag(BagCommand::Info(a)) => bag::info(a),
        Command::Bag(BagCommand::Diff(a)) => bag::diff(a),
        Command::Check(a) => check::check(a),
        Command::Bed(BedCommand::Build(a)) => bed::build(a),
        Command::Bed(BedCommand::Info(a)) => bed::info(a),
        Command::Bench(BenchCommand::Impact(a)) => bench::impact(a),
        Command::Bench(BenchCommand::Touchdown(a)) => bench::touchdown(a),
        Command::Bench(BenchCommand::Rest(a)) => bench::rest(a),
        Command::Calibrate(c) => calibrate::calibrate(c),
    };
    match r {
        Ok(code) => code,
        Err(f) => {
            eprintln!("error: {:#}", f.error);
            f.code
        }
    }
}
