//! The step session: an agent that chooses the planner's own sections on the ideal camera's depth
//! flies exactly the built-in `depth255` flights.

use simrun_experiment::gym::{Action, Session, Status};
use simrun_experiment::run::Silent;
use simrun_experiment::spec::RunSpec;
use simrun_methods::{BeyondRange, read_camera};
use simrun_planner::Planner;

fn spec(map: &str, flights: usize) -> RunSpec {
    RunSpec {
        map: map.into(),
        flights: Some(flights),
        threads: Some(1),
        ..Default::default()
    }
}

#[test]
fn section_actions_from_the_planner_fly_the_built_in_flights() {
    let s = spec("blocks", 3);
    let built_in = s
        .plan()
        .unwrap()
        .execute(None, false, &Default::default(), &Silent)
        .unwrap();
    let session = Session::new(&s).unwrap();
    let mut planner = Planner::new(session.settings.planner);
    let cols = session.sections().1;
    for want in &built_in.runs[0].flights {
        let mut o = session.reset(want.index).unwrap();
        let mut steps = 0;
        while o.status == Status::Flying {
            let img: Vec<f32> = o
                .depth
                .iter()
                .map(|&d| read_camera(d, 255.0, BeyondRange::Clamp))
                .collect();
            let d = planner.decide(&img, o.width, o.height);
            o = session.step(Action::Section(d.row * cols + d.col)).unwrap();
            steps += 1;
        }
        let got = o.record.expect("an ended flight has its record");
        assert_eq!(&got, want, "flight {} after {steps} steps", want.index);
        // Stepping an ended flight is refused, and a reset starts again.
        let e = session.step(Action::Section(0)).unwrap_err().to_string();
        assert!(e.contains("call reset()"), "{e}");
    }
}

#[test]
fn velocity_actions_fly_and_bad_requests_are_errors() {
    let session = Session::new(&spec("coastline", 2)).unwrap();
    let e = session.step(Action::Section(0)).unwrap_err().to_string();
    assert!(e.contains("reset() first"), "{e}");
    let o = session.reset(1).unwrap();
    assert_eq!(o.status, Status::Flying);
    assert_eq!(o.rgb.len(), o.width * o.height * 3);
    assert!(
        o.depth.iter().any(|d| d.is_infinite()),
        "the sky reads +inf"
    );
    let z0 = o.position[2];
    let mut last = o;
    for _ in 0..10 {
        last = session
            .step(Action::Velocity {
                velocity: [0.0, 0.0, 1.0],
                yaw_rate: 0.0,
            })
            .unwrap();
    }
    assert!(
        last.position[2] > z0 + 0.3,
        "climbed from {z0} to {}",
        last.position[2]
    );
    assert!(
        (last.time - 1.0).abs() < 1e-6,
        "10 steps of 0.1 s: {}",
        last.time
    );
    let e = session.reset(2).unwrap_err().to_string();
    assert!(e.contains("flights 0 to 1"), "{e}");
    let e = session.step(Action::Section(289)).unwrap_err().to_string();
    assert!(e.contains("289 sections"), "{e}");
    let e = session
        .step(Action::Velocity {
            velocity: [f32::NAN, 0.0, 0.0],
            yaw_rate: 0.0,
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("finite"), "{e}");
    assert!(
        Session::new(&RunSpec {
            map: "all".into(),
            ..spec("city", 1)
        })
        .is_err()
    );
}
