use super::msgs::{self, *};
use super::{qos_yaml, topics::*};
use crate::telemetry::{Grains, Measured, Observer, ObserverError, RunHeader, Sample, Summary};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// A bag-writing failure, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    #[error("{file}: {msg}")]
    Io { file: String, msg: String },
}

struct Channels {
    wrench: Option<u16>,
    arm: u16,
    joints: Option<u16>,
    odom: u16,
    imu: u16,
    clock: u16,
    /// `/tf` (a lander: its URDF's tree)
    tf: Option<u16>,
    /// created on the first command / reset
    cmd: Option<u16>,
    reset: Option<u16>,
    /// `/dem/grains` (a DEM run, not flight-like, `[dem] grains_hz` > 0)
    grains: Option<u16>,
}

/// Writes a run as a rosbag2-style MCAP file: what it is given, as its
/// run header says (a run whose samples are to carry sensor noise hands it
/// measured samples: wrap it with `Scenario::sensed`, as `twin run`, the
/// study and sweep cases and `twin node` do).
pub struct BagWriter {
    path: PathBuf,
    w: Option<mcap::Writer<BufWriter<File>>>,
    ch: Option<Channels>,
    seq: BTreeMap<u16, u32>,
    /// the samples are measured (their noise in the covariances), not exact
    measured: Option<Measured>,
    /// the lander's frames (`/tf`, `/tf_static`)
    tree: Option<super::tf::TfTree>,
    /// when the grains' next point cloud is due
    cloud: Option<super::cloud::CloudRate>,
    flight_like: bool,
    flush_every: u64,
    since_flush: u64,
    /// messages written
    pub messages: u64,
    /// each channel's topic
    topics: BTreeMap<u16, String>,
    /// resuming: the bag of the run before, moved aside, whose messages up
    /// to the checkpoint are copied over
    resume_src: Option<PathBuf>,
    /// a rosbag2 directory (the bag was asked for as `DIR/`): its
    /// `metadata.yaml` is written when the bag is finished
    dir: Option<PathBuf>,
    /// per channel: type, offered QoS (rosbag2's YAML), messages written
    stats: BTreeMap<u16, (String, String, u64)>,
    /// first and last log time, ns
    span: Option<(u64, u64)>,
}

/// A bag asked for as `DIR/` (a trailing slash) is a rosbag2 directory.
fn is_dir_form(path: &Path) -> bool {
    let s = path.as_os_str().to_string_lossy();
    s.ends_with('/') || s.ends_with(std::path::MAIN_SEPARATOR)
}

impl BagWriter {
    /// Create the file (and its directory) for a run from its start. A path
    /// ending in `/` is a rosbag2 bag directory: the MCAP file inside it is
    /// `DIR/<dir name>_0.mcap` and `metadata.yaml` is written beside it
    /// when the bag is finished (what `ros2 bag` and rosbags open).
    pub fn create(path: &Path) -> Result<Self, WriteError> {
        Self::open(path, None)
    }

    /// The MCAP file a bag path names: itself, or for `DIR/` the file in it.
    pub fn file_path(path: &Path) -> PathBuf {
        if is_dir_form(path) {
            let name = path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| "bag".into());
            path.join(format!("{name}_0.mcap"))
        } else {
            path.to_path_buf()
        }
    }

    fn create_file(path: &Path) -> Result<Self, WriteError> {
        let dir = is_dir_form(path).then(|| path.to_path_buf());
        let path = &Self::file_path(path);
        let file = path.display().to_string();
        let io = |e: &dyn std::fmt::Display| WriteError::Io {
            file: file.clone(),
            msg: e.to_string(),
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| io(&e))?;
        }
        let f = File::create(path).map_err(|e| io(&e))?;
        let w = mcap::WriteOptions::new()
            .profile("ros2")
            .library(format!("twin {}", crate::VERSION))
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(256 * 1024))
            .create(BufWriter::new(f))
            .map_err(|e| io(&e))?;
        Ok(BagWriter {
            path: path.to_path_buf(),
            w: Some(w),
            ch: None,
            seq: BTreeMap::new(),
            measured: None,
            tree: None,
            cloud: None,
            flight_like: false,
            flush_every: 100,
            since_flush: 0,
            messages: 0,
            topics: BTreeMap::new(),
            resume_src: None,
            dir,
            stats: BTreeMap::new(),
            span: None,
        })
    }

    /// Where a resumed run's bag keeps the bag it continues until the
    /// messages before the checkpoint are copied over.
    pub fn resume_source(path: &Path) -> PathBuf {
        let mut s = Self::file_path(path).into_os_string();
        s.push(".resume-src");
        PathBuf::from(s)
    }

    /// Open the bag of a run that goes on from a checkpoint: the bag as the
    /// run left it moves aside (unless an earlier resume already moved it
    /// and did not finish copying: then that one is the source) and a new
    /// file takes its name; the observer's `restore_state` copies the
    /// messages up to the checkpoint over and removes the old file.
    pub fn create_resuming(path: &Path) -> Result<Self, WriteError> {
        let src = Self::resume_source(path);
        Self::open(path, Some(src))
    }

    fn open(path: &Path, resume_src: Option<PathBuf>) -> Result<Self, WriteError> {
        let Some(src) = resume_src else {
            // a fresh run: a source left by a resume that failed belongs to
            // another run and must not be spliced into a later one
            let _ = std::fs::remove_file(Self::resume_source(path));
            return Self::create_file(path);
        };
        let io = |e: &dyn std::fmt::Display| WriteError::Io {
            file: path.display().to_string(),
            msg: e.to_string(),
        };
        let inner = Self::file_path(path);
        if !src.exists() {
            if !inner.exists() {
                return Err(io(&"the bag of the checkpointed run is missing"));
            }
            std::fs::rename(&inner, &src).map_err(|e| io(&e))?;
        }
        let mut w = Self::create_file(path)?;
        w.resume_src = Some(src);
        Ok(w)
    }

    fn err(&self, e: impl std::fmt::Display) -> ObserverError {
        Box::new(WriteError::Io {
            file: self.path.display().to_string(),
            msg: e.to_string(),
        })
    }

    fn channel(
        &mut self,
        topic: &str,
        ty: &str,
        reliable: bool,
        latched: bool,
    ) -> Result<u16, ObserverError> {
        let schema = msgs::schema_text(ty).map_err(|e| self.err(e))?;
        let w = self.w.as_mut().expect("open");
        let sid = w
            .add_schema(ty, "ros2msg", schema.as_bytes())
            .map_err(|e| format!("{}: {e}", topic))?;
        let meta = BTreeMap::from([(
            "offered_qos_profiles".to_string(),
            qos_yaml(reliable, latched),
        )]);
        let id = w
            .add_channel(sid, topic, "cdr", &meta)
            .map_err(|e| format!("{}: {e}", topic))?;
        self.topics.insert(id, topic.to_string());
        self.stats
            .insert(id, (ty.to_string(), qos_yaml(reliable, latched), 0));
        Ok(id)
    }

    fn count(&mut self, channel: u16, log_time: u64) {
        if let Some(s) = self.stats.get_mut(&channel) {
            s.2 += 1;
        }
        self.span = Some(match self.span {
            None => (log_time, log_time),
            Some((a, b)) => (a.min(log_time), b.max(log_time)),
        });
    }

    /// A rosbag2 directory's `metadata.yaml` (version 8, as Jazzy writes
    /// it; strings as JSON, which is YAML).
    fn write_metadata_yaml(&self) -> Result<(), ObserverError> {
        let Some(dir) = &self.dir else {
            return Ok(());
        };
        let q = |s: &str| serde_json::to_string(s).unwrap_or_else(|_| "\"\"".into());
        let (t0, t1) = self.span.unwrap_or((0, 0));
        let n: u64 = self.stats.values().map(|s| s.2).sum();
        let file = self
            .path
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut y = format!(
            "rosbag2_bagfile_information:\n  version: 8\n  storage_identifier: mcap\n  duration:\n    nanoseconds: {}\n  starting_time:\n    nanoseconds_since_epoch: {t0}\n  message_count: {n}\n  topics_with_message_count:\n",
            t1 - t0
        );
        for (id, (ty, qos, c)) in &self.stats {
            y += &format!(
                "    - topic_metadata:\n        name: {}\n        type: {}\n        serialization_format: cdr\n        offered_qos_profiles: {}\n        type_description_hash: \"\"\n      message_count: {c}\n",
                q(&self.topics[id]),
                q(ty),
                q(qos)
            );
        }
        y += &format!(
            "  compression_format: \"\"\n  compression_mode: \"\"\n  relative_file_paths:\n    - {f}\n  files:\n    - path: {f}\n      starting_time:\n        nanoseconds_since_epoch: {t0}\n      duration:\n        nanoseconds: {}\n      message_count: {n}\n  custom_data: {{}}\n  ros_distro: jazzy\n",
            t1 - t0,
            f = q(&file)
        );
        let p = dir.join("metadata.yaml");
        std::fs::write(&p, y).map_err(|e| format!("{}: {e}", p.display()))?;
        Ok(())
    }

    /// Copy the messages `from..to` (in file order) of the bag at `src`
    /// into this one, as they were (channel, sequence, times, bytes).
    fn copy_messages(&mut self, src: &Path, from: u64, to: u64) -> Result<(), ObserverError> {
        let bytes = std::fs::read(src).map_err(|e| format!("{}: {e}", src.display()))?;
        let mut k = 0u64;
        let opts = mcap::read::Options::ValidateChunkCrcs.into();
        for m in mcap::MessageStream::new_with_options(&bytes, opts)
            .map_err(|e| format!("{}: {e}", src.display()))?
        {
            if k >= to {
                break;
            }
            // a bag cut short by a crash ends in a broken record: what
            // lies before it is whole
            let Ok(m) = m else { break };
            if k >= from {
                let want = self.topics.get(&m.channel.id);
                if want != Some(&m.channel.topic) {
                    return Err(format!(
                        "{}: message {k} is on channel {} `{}`, which this run has as {:?}",
                        src.display(),
                        m.channel.id,
                        m.channel.topic,
                        want
                    )
                    .into());
                }
                let header = mcap::records::MessageHeader {
                    channel_id: m.channel.id,
                    sequence: m.sequence,
                    log_time: m.log_time,
                    publish_time: m.publish_time,
                };
                self.w
                    .as_mut()
                    .expect("open")
                    .write_to_known_channel(&header, &m.data)
                    .map_err(|e| self.err(e))?;
                self.count(m.channel.id, m.log_time);
            }
            k += 1;
        }
        if k < to {
            return Err(format!(
                "{}: holds {k} whole messages, the checkpoint counts {to}",
                src.display()
            )
            .into());
        }
        Ok(())
    }

    fn put<T: RosMessage>(
        &mut self,
        channel: u16,
        stamp_ns: i64,
        m: &T,
    ) -> Result<(), ObserverError> {
        let data = to_cdr(m).map_err(|e| self.err(e))?;
        let seq = self.seq.entry(channel).or_insert(0);
        *seq += 1;
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: *seq,
            log_time: stamp_ns.max(0) as u64,
            publish_time: stamp_ns.max(0) as u64,
        };
        let r = self
            .w
            .as_mut()
            .expect("open")
            .write_to_known_channel(&header, &data);
        r.map_err(|e| self.err(e))?;
        self.messages += 1;
        self.count(channel, header.log_time);
        Ok(())
    }
}

impl BagWriter {
    /// Record a message on a topic of the caller's, at `stamp_ns` (log
    /// time); the channel (`T`'s schema, the QoS given) is made on the
    /// topic's first message. What a node records beside the run's own
    /// topics (`twin estimate`: the telemetry it used and its estimates).
    pub fn record<T: RosMessage>(
        &mut self,
        topic: &str,
        reliable: bool,
        latched: bool,
        stamp_ns: i64,
        m: &T,
    ) -> Result<(), ObserverError> {
        let c = match self.topics.iter().find(|(_, t)| t.as_str() == topic) {
            Some((c, _)) => *c,
            None => self.channel(topic, T::TYPE, reliable, latched)?,
        };
        self.put(c, stamp_ns, m)
    }

    /// Close the current chunk and flush the file: what was recorded so
    /// far survives a crash.
    pub fn flush(&mut self) -> Result<(), ObserverError> {
        self.w
            .as_mut()
            .expect("open")
            .flush()
            .map_err(|e| self.err(e))
    }

    /// Finish a bag that holds no run (no summary): the footer and index
    /// (and a bag directory's metadata.yaml).
    pub fn close(mut self) -> Result<(), ObserverError> {
        let mut w = self.w.take().expect("close once");
        let finished = w.finish().map_err(|e| self.err(e));
        let meta = self.write_metadata_yaml();
        finished.and(meta)
    }

    /// Record a command the node accepted, at the simulation time it took
    /// effect (log time); the message is stored as received.
    pub fn record_command(
        &mut self,
        stamp_ns: i64,
        cmd: &ApproachCommand,
    ) -> Result<(), ObserverError> {
        let c = match self.ch.as_ref().expect("started").cmd {
            Some(c) => c,
            None => {
                let c = self.channel(APPROACH_CMD, ApproachCommand::TYPE, true, false)?;
                self.ch.as_mut().expect("started").cmd = Some(c);
                c
            }
        };
        self.put(c, stamp_ns, cmd)
    }

    /// Record a reset of the touchdown, at the simulation time it happened.
    pub fn record_reset(&mut self, stamp_ns: i64) -> Result<(), ObserverError> {
        let c = match self.ch.as_ref().expect("started").reset {
            Some(c) => c,
            None => {
                let c = self.channel(RESET, Empty::TYPE, true, false)?;
                self.ch.as_mut().expect("started").reset = Some(c);
                c
            }
        };
        self.put(c, stamp_ns, &Empty::default())
    }
}

impl Observer for BagWriter {
    fn start(&mut self, h: &RunHeader) -> Result<(), ObserverError> {
        let resolved = h.resolved_json.clone();
        self.flush_every = h.output_rate_hz.round().max(1.0) as u64;
        self.measured = h.measured;
        self.flight_like = h.flight_like();
        let mut metadata = BTreeMap::from([
            ("twin_version".to_string(), crate::VERSION.to_string()),
            ("scenario_name".to_string(), h.name.clone()),
        ]);
        if !self.flight_like {
            // a flight-like bag keeps the truth out: telemetry only
            metadata.insert("scenario_file".to_string(), h.source.clone());
            metadata.insert("scenario_resolved".to_string(), resolved.clone());
        }
        let meta = mcap::records::Metadata {
            name: "twin".into(),
            metadata,
        };
        self.w
            .as_mut()
            .expect("open")
            .write_metadata(&meta)
            .map_err(|e| self.err(e))?;
        if let Some(lander) = &h.lander {
            let c = self.channel(ROBOT_DESCRIPTION, StringMsg::TYPE, true, true)?;
            self.put(
                c,
                0,
                &StringMsg {
                    data: lander.urdf_text.clone(),
                },
            )?;
            match super::tf::TfTree::from_urdf(&lander.urdf_text, &lander.spring_joint) {
                Ok(tree) => {
                    let c = self.channel(TF_STATIC, TfMessage::TYPE, true, true)?;
                    self.put(c, 0, &tree.static_message())?;
                    self.tree = Some(tree);
                }
                Err(e) => log::warn!("{}: no /tf in the bag: {e}", self.path.display()),
            }
        }
        let full = !self.flight_like;
        if full {
            let c = self.channel(SCENARIO, StringMsg::TYPE, true, true)?;
            self.put(c, 0, &StringMsg { data: resolved })?;
        }
        self.ch = Some(Channels {
            wrench: if full {
                Some(self.channel(WRENCH, WrenchStamped::TYPE, true, false)?)
            } else {
                None
            },
            arm: self.channel(ARM_STATE, ArmState::TYPE, true, false)?,
            joints: if full {
                Some(self.channel(JOINT_STATES, JointState::TYPE, true, false)?)
            } else {
                None
            },
            odom: self.channel(ODOM, Odometry::TYPE, true, false)?,
            imu: self.channel(IMU, Imu::TYPE, true, false)?,
            clock: self.channel(CLOCK, Clock::TYPE, false, false)?,
            tf: match self.tree {
                Some(_) => Some(self.channel(TF, TfMessage::TYPE, true, false)?),
                None => None,
            },
            cmd: None,
            reset: None,
            grains: None,
        });
        // the grains are truth: a flight-like bag has none
        self.cloud = h
            .grains_hz
            .filter(|_| full)
            .and_then(super::cloud::CloudRate::new);
        if self.cloud.is_some() {
            let c = self.channel(GRAINS, PointCloud2::TYPE, true, false)?;
            self.ch.as_mut().expect("started").grains = Some(c);
        }
        Ok(())
    }

    fn wants_grains(&self, stamp_ns: i64) -> bool {
        self.cloud.is_some_and(|c| c.due(stamp_ns))
    }

    fn grains(&mut self, stamp_ns: i64, g: &Grains<'_>) -> Result<(), ObserverError> {
        let (Some(c), Some(rate)) = (self.ch.as_ref().and_then(|c| c.grains), self.cloud.as_mut())
        else {
            return Ok(());
        };
        rate.sent(stamp_ns);
        self.put(c, stamp_ns, &super::cloud::grain_cloud(stamp_ns, g))
    }

    fn sample(&mut self, s: &Sample) -> Result<(), ObserverError> {
        let ns = s.stamp_ns;
        let ch = self.ch.as_ref().expect("started");
        let (cw, ca, cj, co, ci, cc) = (ch.wrench, ch.arm, ch.joints, ch.odom, ch.imu, ch.clock);
        let ct = ch.tf;
        let f = super::Frame::of(s).with_noise(self.measured.as_ref());
        self.put(cc, ns, &f.clock)?;
        if let Some(cw) = cw {
            self.put(cw, ns, &f.wrench)?;
        }
        self.put(ca, ns, &f.arm)?;
        if let Some(cj) = cj {
            self.put(cj, ns, &f.joints)?;
        }
        self.put(co, ns, &f.odom)?;
        self.put(ci, ns, &f.imu)?;
        if let (Some(ct), Some(m)) = (ct, self.tree.as_ref().map(|t| t.moving_message(s))) {
            self.put(ct, ns, &m)?;
        }
        self.since_flush += 1;
        if self.since_flush >= self.flush_every {
            self.since_flush = 0;
            // closes the chunk and flushes the file: a crash after this loses nothing before it
            self.w
                .as_mut()
                .expect("open")
                .flush()
                .map_err(|e| self.err(e))?;
        }
        Ok(())
    }

    fn save_state(&mut self, w: &mut crate::state::StateWriter) -> Result<(), ObserverError> {
        // everything so far into the file, and onto the disk, first: the
        // resumed run copies it (a lost node keeps what was synced)
        self.w
            .as_mut()
            .expect("open")
            .flush()
            .map_err(|e| self.err(e))?;
        std::fs::File::open(&self.path)
            .and_then(|f| f.sync_data())
            .map_err(|e| self.err(e))?;
        w.section("bag");
        w.u64(self.messages);
        w.u64(self.since_flush);
        let seq: Vec<u32> = self.seq.iter().flat_map(|(c, s)| [*c as u32, *s]).collect();
        w.u32s(&seq);
        let ch = self.ch.as_ref().expect("started");
        for c in [ch.cmd, ch.reset] {
            w.bool(c.is_some());
        }
        w.bool(self.cloud.is_some());
        if let Some(c) = self.cloud {
            w.u64(c.next_ns() as u64);
        }
        Ok(())
    }

    fn restore_state(
        &mut self,
        r: &mut crate::state::StateReader<'_>,
    ) -> Result<(), ObserverError> {
        let src = self.resume_src.clone().ok_or_else(|| {
            self.err("the bag was not opened to resume (BagWriter::create_resuming)")
        })?;
        r.section("bag")?;
        let messages = r.u64()?;
        let since_flush = r.u64()?;
        let seq = r.u32s()?;
        let (cmd, reset) = (r.bool()?, r.bool()?);
        if cmd {
            let c = self.channel(APPROACH_CMD, ApproachCommand::TYPE, true, false)?;
            self.ch.as_mut().expect("started").cmd = Some(c);
        }
        if reset {
            let c = self.channel(RESET, Empty::TYPE, true, false)?;
            self.ch.as_mut().expect("started").reset = Some(c);
        }
        if r.bool()? != self.cloud.is_some() {
            return Err(self.err("the checkpoint and this run differ in grain clouds"));
        }
        if let Some(c) = self.cloud.as_mut() {
            c.set_next_ns(r.u64()? as i64);
        }
        // what start() wrote is the run's first messages again
        let ours = self.messages;
        self.copy_messages(&src, ours, messages)?;
        self.seq = seq.chunks_exact(2).map(|c| (c[0] as u16, c[1])).collect();
        self.messages = messages;
        self.since_flush = since_flush;
        self.w
            .as_mut()
            .expect("open")
            .flush()
            .map_err(|e| self.err(e))?;
        std::fs::remove_file(&src).map_err(|e| format!("{}: {e}", src.display()))?;
        self.resume_src = None;
        Ok(())
    }

    fn finish(&mut self, summary: &Summary) -> Result<(), ObserverError> {
        let json = serde_json::to_string(summary).map_err(|e| self.err(e))?;
        let mut w = self.w.take().expect("finish once");
        if !self.flight_like {
            w.write_metadata(&mcap::records::Metadata {
                name: "twin_summary".into(),
                metadata: BTreeMap::from([("summary_json".to_string(), json)]),
            })
            .map_err(|e| self.err(e))?;
        }
        // the directory's metadata even when the file could not be finished
        let finished = w.finish().map_err(|e| self.err(e));
        let meta = self.write_metadata_yaml();
        finished.and(meta)
    }
}

impl Drop for BagWriter {
    fn drop(&mut self) {
        // a run that failed mid-way still gets a complete, readable file
        if let Some(mut w) = self.w.take() {
            let _ = w.finish();
            let _ = self.write_metadata_yaml();
        }
    }
}
