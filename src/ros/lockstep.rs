//! Lockstep with GNC software: `twin node`'s services, as Gazebo's world
//! control offers them. Simulation time moves only as asked; `/clock`
//! tells it.
//!
//! | service | type | what it does |
//! |---|---|---|
//! | `/twin/set_running` | std_srvs/srv/SetBool | `data: true` runs (paced by the real-time factor), `false` pauses |
//! | `/twin/step` | twin_msgs/srv/Step | advance `samples` output samples as fast as the model goes, then pause; the response comes when the last is published |
//! | `/twin/run_until` | twin_msgs/srv/RunUntil | run to the first sample at or after `stamp`, then pause; likewise |
//! | `/twin/reset` | std_srvs/srv/Trigger | restart the touchdown (as the `/twin/reset` topic; the clock goes on) |
//!
//! Services use the "enhanced" RPC-over-DDS mapping that ROS 2's default
//! middleware (Fast DDS) speaks: request `rq/twin/stepRequest`, reply
//! `rr/twin/stepReply`, no header in the payload. A bad request (step 0
//! or more than [`MAX_STEP`], a time not after the simulation's, a second
//! step while one is under way) gets `success: false` and a message naming
//! the field; the node goes on.

use super::{create_err, name, Inbox, NodeError, RELIABLE};
use crate::record::msgs::{
    Empty, RunUntilRequest, SetBoolRequest, StampedResponse, StepRequest, SuccessResponse, Time,
};
use ros2_client::service::ServiceMapping;
use ros2_client::{Node, ServiceTypeName};
use std::sync::mpsc;
use tokio::sync::oneshot;

impl ros2_client::Message for SetBoolRequest {}
impl ros2_client::Message for SuccessResponse {}
impl ros2_client::Message for StepRequest {}
impl ros2_client::Message for RunUntilRequest {}
impl ros2_client::Message for StampedResponse {}
impl ros2_client::Message for Empty {}

/// Most samples one step may ask for.
pub const MAX_STEP: u32 = 10_000_000;

pub const SET_RUNNING: &str = "/twin/set_running";
pub const STEP: &str = "/twin/step";
pub const RUN_UNTIL: &str = "/twin/run_until";
pub const RESET: &str = "/twin/reset";

/// What the loop answers.
#[derive(Debug)]
pub struct Reply {
    pub success: bool,
    pub message: String,
    /// simulation time of the last published sample, ns
    pub stamp_ns: i64,
}

/// A request for the loop, with where its answer goes.
#[derive(Debug)]
pub enum Control {
    Run(bool, oneshot::Sender<Reply>),
    Step(u32, oneshot::Sender<Reply>),
    /// simulation time, s
    Until(f64, oneshot::Sender<Reply>),
    Reset(oneshot::Sender<Reply>),
}

/// A step request checked (the rules that need no simulation state).
pub fn step_of(r: &StepRequest) -> Result<u32, String> {
    match r.samples {
        0 => Err("`samples` is 0: step at least 1 sample".into()),
        n if n > MAX_STEP => Err(format!("`samples` is {n}, beyond the accepted {MAX_STEP}")),
        n => Ok(n),
    }
}

/// A run-until request's time, s, checked for form (the loop checks it is
/// ahead of the simulation).
pub fn until_of(r: &RunUntilRequest) -> Result<f64, String> {
    if r.stamp.nanosec >= 1_000_000_000 || r.stamp.sec < 0 {
        return Err(format!(
            "`stamp` is {} s {} ns, not a time (sec >= 0, nanosec < 1e9)",
            r.stamp.sec, r.stamp.nanosec
        ));
    }
    Ok(r.stamp.to_nanos() as f64 * 1e-9)
}

fn success(r: Reply) -> SuccessResponse {
    SuccessResponse {
        success: r.success,
        message: r.message,
    }
}

fn stamped(r: Reply) -> StampedResponse {
    StampedResponse {
        success: r.success,
        message: r.message,
        stamp: Time::from_nanos(r.stamp_ns.max(0)),
    }
}

/// Serve `service`: each request checked by `control` (an error answered at
/// once), else handed to the loop, and the loop's answer sent back.
fn serve<Req, Resp>(
    node: &mut Node,
    rt: &tokio::runtime::Runtime,
    service: &'static str,
    ty: (&str, &str),
    tx: &mpsc::SyncSender<Inbox>,
    control: fn(Req, oneshot::Sender<Reply>) -> Result<Control, String>,
    respond: fn(Reply) -> Resp,
) -> Result<(), NodeError>
where
    Req: ros2_client::Message + Clone + Send + Sync + 'static,
    Resp: ros2_client::Message + Send + Sync + 'static,
{
    let server = node
        .create_server::<Req, Resp>(
            ServiceMapping::Enhanced,
            &name(service)?,
            &ServiceTypeName::new(ty.0, ty.1),
            RELIABLE,
            RELIABLE,
        )
        .map_err(create_err(service))?;
    let tx = tx.clone();
    let server = std::sync::Arc::new(server);
    let handle = rt.handle().clone();
    rt.spawn(async move {
        loop {
            let (id, req) = match server.async_receive_request().await {
                Ok(x) => x,
                Err(e) => {
                    log::warn!("{service}: undecodable request: {e:?}");
                    continue;
                }
            };
            let (otx, orx) = oneshot::channel();
            let fail = |message: String| Reply {
                success: false,
                message,
                stamp_ns: 0,
            };
            // the answer is awaited in a task of its own, so the next request
            // (a second step while one is under way) reaches the loop at once
            let early = match control(req, otx) {
                Err(e) => {
                    log::warn!("{service}: {e}; request refused");
                    Some(fail(format!("{service}: {e}")))
                }
                Ok(c) => tx
                    .try_send(Inbox::Control(c))
                    .is_err()
                    .then(|| fail(format!("{service}: the node's queue is full; try again"))),
            };
            let server = server.clone();
            handle.spawn(async move {
                let reply = match early {
                    Some(r) => r,
                    None => orx.await.unwrap_or_else(|_| Reply {
                        success: false,
                        message: format!("{service}: the node stopped before it was done"),
                        stamp_ns: 0,
                    }),
                };
                if let Err(e) = server.async_send_response(id, respond(reply)).await {
                    log::warn!("{service}: response not sent: {e:?}");
                }
            });
        }
    });
    Ok(())
}

/// The four services, their requests to `tx`.
pub(super) fn services(
    node: &mut Node,
    rt: &tokio::runtime::Runtime,
    tx: &mpsc::SyncSender<Inbox>,
) -> Result<(), NodeError> {
    serve(
        node,
        rt,
        SET_RUNNING,
        ("std_srvs", "SetBool"),
        tx,
        |r: SetBoolRequest, o| Ok(Control::Run(r.data, o)),
        success,
    )?;
    serve(
        node,
        rt,
        STEP,
        ("twin_msgs", "Step"),
        tx,
        |r: StepRequest, o| Ok(Control::Step(step_of(&r)?, o)),
        stamped,
    )?;
    serve(
        node,
        rt,
        RUN_UNTIL,
        ("twin_msgs", "RunUntil"),
        tx,
        |r: RunUntilRequest, o| Ok(Control::Until(until_of(&r)?, o)),
        stamped,
    )?;
    serve(
        node,
        rt,
        RESET,
        ("std_srvs", "Trigger"),
        tx,
        |_: Empty, o| Ok(Control::Reset(o)),
        success,
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_requests_name_the_field() {
        assert_eq!(step_of(&StepRequest { samples: 10 }), Ok(10));
        let e = step_of(&StepRequest { samples: 0 }).unwrap_err();
        assert!(e.contains("`samples` is 0"), "{e}");
        let e = step_of(&StepRequest {
            samples: MAX_STEP + 1,
        })
        .unwrap_err();
        assert!(e.contains("`samples` is 10000001, beyond"), "{e}");
        let ok = RunUntilRequest {
            stamp: Time {
                sec: 2,
                nanosec: 500_000_000,
            },
        };
        assert_eq!(until_of(&ok), Ok(2.5));
        let e = until_of(&RunUntilRequest {
            stamp: Time {
                sec: 1,
                nanosec: 1_000_000_000,
            },
        })
        .unwrap_err();
        assert!(e.contains("`stamp` is 1 s 1000000000 ns"), "{e}");
    }
}
