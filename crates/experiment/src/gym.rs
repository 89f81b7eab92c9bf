//! One flight at a time, stepped by an agent outside simrun (the Python package's Gymnasium
//! environment): a [`Session`] starts flight `i` of a suite on one map ([`Session::reset`]) and
//! flies one control period per [`Session::step`], with the agent's [`Action`]: a planner section,
//! turned into a command exactly as the paper's pilot turns the planner's choice into one, or a
//! velocity and yaw rate.
//!
//! The flight runs on a thread of its own, which owns the world, the renderer and the frame; calls
//! exchange owned observations with it, so a session can be held by a caller that needs `Send` and
//! `Sync` values (a Python object).

use crate::spec::RunSpec;
use anyhow::{Result, anyhow, bail};
use simrun_camera::{CpuRenderer, Frame, Renderer, Scene};
use simrun_harness::suite::{route, world_seed};
use simrun_harness::{Event, Flight, FlightRecord, Settings, Steering, Suite};
use simrun_physics::Command;
use std::sync::Mutex;
use std::sync::mpsc::{Receiver, Sender, channel};

/// What the agent does for one control period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Action {
    /// Fly towards planner section `row * cols + col`, as the paper's pilot flies the section the
    /// planner chose (the centre section flies at the goal).
    Section(usize),
    /// Fly at this world-frame velocity (m/s), turning at `yaw_rate` (rad/s, counter-clockwise).
    Velocity { velocity: [f32; 3], yaw_rate: f32 },
}

/// How the flight stands after a reset or a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    Flying,
    Collision,
    Reached,
    Timeout,
}

impl Status {
    pub fn name(self) -> &'static str {
        match self {
            Status::Flying => "flying",
            Status::Collision => "collision",
            Status::Reached => "reached",
            Status::Timeout => "timeout",
        }
    }
}

/// What the agent senses: the camera's frame and the drone's state. After the flight has ended, the
/// last frame flown, and the flight's record.
#[derive(Clone, Debug)]
pub struct Obs {
    pub flight: usize,
    pub width: usize,
    pub height: usize,
    /// Row-major RGB, `width * height * 3`.
    pub rgb: Vec<u8>,
    /// Ground-truth depth along the optical axis (m), +inf where nothing is hit.
    pub depth: Vec<f32>,
    /// The body's centre, world frame, z up (m).
    pub position: [f32; 3],
    /// Body to world rotation, as a quaternion `[x, y, z, w]`.
    pub rotation: [f32; 4],
    /// The camera's pose, the one the frame was rendered from: its optical centre (world frame, m;
    /// at the drone's nose, ahead of the body's centre) and its camera-to-world rotation `[x, y, z,
    /// w]` (camera axes: `x` forward along the optical axis, `y` left, `z` up). A pixel's point is
    /// `camera_position + camera_rotation * (depth * ray)`, with `ray` from [`Session::intrinsics`].
    pub camera_position: [f32; 3],
    pub camera_rotation: [f32; 4],
    /// World frame (m/s).
    pub velocity: [f32; 3],
    /// The route's goal, world frame (m).
    pub goal: [f32; 3],
    /// Simulated time since the start (s).
    pub time: f64,
    pub status: Status,
    /// The flight's record, once it has ended.
    pub record: Option<FlightRecord>,
}

impl Obs {
    /// Horizontal distance to the goal (m).
    pub fn goal_distance(&self) -> f32 {
        let dx = self.goal[0] - self.position[0];
        let dy = self.goal[1] - self.position[1];
        (dx * dx + dy * dy).sqrt()
    }
}

enum Request {
    Reset(usize),
    Step(Action),
}

/// One map of a suite, flown a flight at a time.
pub struct Session {
    pub suite: Suite,
    pub settings: Settings,
    pub map: String,
    tx: Option<Sender<Request>>,
    rx: Mutex<Receiver<Result<Obs, String>>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Session {
    /// A session on `spec`'s map (one map, not `all`), suite, worlds and flight settings; its method
    /// is not used (the agent decides). Everything is checked here, before any flight.
    pub fn new(spec: &RunSpec) -> Result<Session> {
        if spec.map == "all" {
            bail!("a session flies one map: give one of the suite's maps, not `all`");
        }
        let plan = spec.plan()?;
        let (map, cfg) = plan.maps.into_iter().next().expect("one map");
        let (suite, settings) = (plan.suite, plan.settings);
        if settings.renderer != simrun_harness::RendererKind::Cpu {
            bail!("a session renders on the CPU only");
        }
        let (tx, requests) = channel::<Request>();
        let (replies, rx) = channel();
        let (s, st, m) = (suite.clone(), settings.clone(), map.clone());
        let thread = std::thread::Builder::new()
            .name(format!("simrun-session-{map}"))
            .spawn(move || serve(&s, &st, &m, &cfg, requests, replies))?;
        Ok(Session {
            suite,
            settings,
            map,
            tx: Some(tx),
            rx: Mutex::new(rx),
            thread: Some(thread),
        })
    }

    /// The number of planner sections (rows, columns).
    /// The camera's pinhole intrinsics (pixels): the image size, focal lengths and principal
    /// point, as every flight of the session renders with (`simrun_camera::Intrinsics`).
    pub fn intrinsics(&self) -> simrun_camera::Intrinsics {
        simrun_camera::Intrinsics::from_hfov(
            self.settings.camera_width,
            self.settings.camera_height,
            self.settings.camera_hfov_deg,
        )
    }

    pub fn sections(&self) -> (usize, usize) {
        (self.settings.planner.rows, self.settings.planner.cols)
    }

    /// The control period (s).
    pub fn period(&self) -> f32 {
        1.0 / self.settings.control_hz
    }

    fn ask(&self, r: Request) -> Result<Obs> {
        let Some(tx) = self.tx.as_ref() else {
            bail!("the session is closed");
        };
        tx.send(r)
            .map_err(|_| anyhow!("the session's flight thread has stopped"))?;
        let rx = self.rx.lock().unwrap_or_else(|p| p.into_inner());
        rx.recv()
            .map_err(|_| anyhow!("the session's flight thread has stopped"))?
            .map_err(anyhow::Error::msg)
    }

    /// Start flight `flight` of the suite (0 to `flights - 1`) and return its first observation.
    pub fn reset(&self, flight: usize) -> Result<Obs> {
        if flight >= self.suite.flights {
            bail!(
                "flight {flight}: the suite `{}` has flights 0 to {}",
                self.suite.name,
                self.suite.flights - 1
            );
        }
        self.ask(Request::Reset(flight))
    }

    /// Fly one control period with `action`. An error if no flight is under way or it has ended.
    pub fn step(&self, action: Action) -> Result<Obs> {
        let (rows, cols) = self.sections();
        match action {
            Action::Section(a) if a >= rows * cols => {
                bail!(
                    "section {a}: there are {} sections (0 to {})",
                    rows * cols,
                    rows * cols - 1
                )
            }
            Action::Velocity { velocity, yaw_rate }
                if !velocity.iter().all(|v| v.is_finite()) || !yaw_rate.is_finite() =>
            {
                bail!("velocity {velocity:?} and yaw rate {yaw_rate} must be finite")
            }
            _ => {}
        }
        self.ask(Request::Step(action))
    }
}

impl Session {
    /// End the flight thread (and free its world and frame); later calls are errors. Dropping the
    /// session does the same.
    pub fn close(&mut self) {
        drop(self.tx.take());
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }

    /// Whether [`Session::close`] has run.
    pub fn is_closed(&self) -> bool {
        self.thread.is_none()
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        self.close();
    }
}

fn observe(flight: usize, f: &Flight, goal: [f32; 3], status: Status) -> Obs {
    let o = f.observation();
    Obs {
        flight,
        width: o.frame.width,
        height: o.frame.height,
        rgb: o.frame.rgb.clone(),
        depth: o.frame.depth.clone(),
        position: o.state.position.to_array(),
        rotation: o.state.rotation.to_array(),
        camera_position: o.pose.position.to_array(),
        camera_rotation: o.pose.rotation.to_array(),
        velocity: o.state.velocity.to_array(),
        goal,
        time: o.state.time,
        status,
        record: None,
    }
}

fn status_of(e: &Event) -> Status {
    match e {
        Event::None => Status::Flying,
        Event::Collision(_) => Status::Collision,
        Event::Reached => Status::Reached,
        Event::Timeout => Status::Timeout,
    }
}

/// The flight thread: serves requests until the session is dropped.
fn serve(
    suite: &Suite,
    settings: &Settings,
    map: &str,
    cfg: &simrun_world::WorldConfig,
    requests: Receiver<Request>,
    replies: Sender<Result<Obs, String>>,
) {
    let mut renderer = CpuRenderer::new();
    renderer.set_depth_limit(f32::INFINITY);
    let mut frame = Frame::default();
    let mut next = None;
    // Why a step is refused while no flight is under way.
    let mut idle = "no flight under way: call reset() first";
    loop {
        let i = match next.take() {
            Some(i) => i,
            None => match requests.recv() {
                Ok(Request::Reset(i)) => i,
                Ok(Request::Step(_)) => {
                    let _ = replies.send(Err(idle.into()));
                    continue;
                }
                Err(_) => return,
            },
        };
        idle = "no flight under way: call reset() first";
        let world = simrun_world::generate(cfg, world_seed(suite, map, i));
        let scene = Scene::from_world(&world);
        let r = match route(suite, map, i, &world) {
            Ok(r) => r,
            Err(e) => {
                let _ = replies.send(Err(format!("flight {i} of {map}: {e}")));
                continue;
            }
        };
        let mut flight = match Flight::reset(
            &world,
            &scene,
            &r,
            settings,
            suite,
            &mut renderer,
            &mut frame,
            true,
        ) {
            Ok(f) => f,
            Err(e) => {
                let _ = replies.send(Err(format!("flight {i} of {map}: {e}")));
                continue;
            }
        };
        let steering = Steering::new(&r, settings, suite);
        let (rows, cols) = (settings.planner.rows, settings.planner.cols);
        let (w, h) = (settings.camera_width, settings.camera_height);
        let dt = 1.0 / settings.control_hz;
        idle = "the flight has ended (collision, goal or timeout): call reset()";
        let mut last = observe(i, &flight, r.goal, status_of(flight.event()));
        if last.status != Status::Flying {
            last.record = Some(flight.finish().0);
            let _ = replies.send(Ok(last));
            continue;
        }
        let _ = replies.send(Ok(last));
        loop {
            let action = match requests.recv() {
                Ok(Request::Step(a)) => a,
                Ok(Request::Reset(j)) => {
                    next = Some(j);
                    break;
                }
                Err(_) => return,
            };
            let obs = flight.observation();
            let cmd = match action {
                Action::Section(a) => {
                    let d = settings
                        .planner
                        .decision(a / cols, a % cols, w, h)
                        .expect("section checked by the session");
                    debug_assert!(a / cols < rows);
                    let c = steering.command(&obs, &d);
                    flight.count_decision(&d);
                    c
                }
                Action::Velocity { velocity, yaw_rate } => Command {
                    velocity: glam::Vec3::from_array(velocity),
                    yaw: obs.state.yaw() + yaw_rate * dt,
                },
            };
            match flight.step(cmd) {
                Ok(e) => {
                    let status = status_of(&e);
                    let mut o = observe(i, &flight, r.goal, status);
                    if status != Status::Flying {
                        o.record = Some(flight.finish().0);
                        let _ = replies.send(Ok(o));
                        break;
                    }
                    let _ = replies.send(Ok(o));
                }
                Err(e) => {
                    let _ = replies.send(Err(format!("flight {i} of {map}: {e}")));
                    break;
                }
            }
        }
    }
}
