//! The planner's rules, one file each, listed once in the [`rules!`] call at the bottom of this
//! file. Adding a rule is a file with a type that implements [`SectionRule`] and one line in that
//! list: the list makes the [`Rule`] enum (the rule's serialized form in result files is
//! `{"rule": "<variant in snake_case>", <the type's fields>}`), its dispatch, and the registry
//! ([`Rule::entries`]) that users pick rules from by [`SectionRule::NAME`]. `toy.rs` is a rule
//! made this way in a unit test.

use serde::{Deserialize, Serialize};

use crate::{Decision, Motion, Planner, View};

pub mod clearance;
pub mod guide;
pub mod max_sum;
pub mod primitives;
pub mod threat;
#[cfg(test)]
mod toy;

pub use clearance::Clearance;
pub use max_sum::MaxSum;
pub use primitives::Primitives;
pub use threat::Threat;

/// What a rule is built from: the settings a user picks and the constants of the drone's physics
/// (the caller fills them; the planner knows no physics).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RuleInputs {
    /// Perez's threat distance, in the method's units.
    pub threat_distance: f32,
    /// The clearance rule's constants for the flight (its physics and the method's latency).
    pub clearance: Clearance,
    /// The primitives rule's constants for the flight (its physics and the method's latency).
    pub primitives: Primitives,
}

/// One frame to decide on.
#[derive(Clone, Copy, Debug)]
pub struct Frame<'a> {
    /// The depth-like image, row-major, `width * height` pixels (checked by the planner).
    pub image: &'a [f32],
    pub width: usize,
    pub height: usize,
    /// The camera's view of the sections and the cruise speed (m/s), when the caller has one
    /// ([`Planner::decide_toward`]); rules that are not goal-directed ignore it.
    pub toward: Option<(&'a View<'a>, f32)>,
    /// The flight's motion at the frame, when the caller has it ([`Planner::decide_moving`]);
    /// only rules that plan motion read it.
    pub motion: Option<&'a Motion>,
}

/// A way of choosing a section. A rule is plain data (its parameters), serialized into result
/// files as part of the settings; its logic is [`SectionRule::decide`], which may use the
/// planner's helpers (integral images, corridor distances) and buffers.
pub trait SectionRule: Copy + Into<Rule> {
    /// The name users pick the rule by (command line, suite files, Python).
    const NAME: &'static str;
    /// One line for help texts.
    const SUMMARY: &'static str;
    /// Whether the rule reads metres (a run must then feed the planner metric depth).
    const METRIC: bool = false;
    /// Whether the rule plans motion: it reads the frame's [`Motion`], remembers frames across
    /// a flight, and its decisions carry the velocity to fly ([`Decision::velocity`]).
    const MOTION: bool = false;
    /// The rule for a flight.
    fn new(inputs: &RuleInputs) -> Self;
    /// The rule with the inputs that follow from the flight's physics and latency taken anew
    /// (after the latency is measured); what the user chose is kept. By default, itself.
    fn refreshed(self, _inputs: &RuleInputs) -> Self {
        self
    }
    /// The section for `frame`.
    fn decide(&self, planner: &mut Planner, frame: &Frame) -> Decision;
    /// The stopping constants of a goal-directed rule, whose chosen section the pilot flies at
    /// the speed its near distance allows ([`Clearance::speed_for`]); `None` for the rules whose
    /// decisions steer towards the chosen section's centre pixel.
    fn clearance(&self) -> Option<Clearance> {
        None
    }
}

/// A rule as users pick it, from [`Rule::entries`].
#[derive(Clone, Copy, Debug)]
pub struct RuleEntry {
    /// [`SectionRule::NAME`].
    pub name: &'static str,
    /// [`SectionRule::SUMMARY`].
    pub summary: &'static str,
    /// [`SectionRule::METRIC`].
    pub metric: bool,
    /// [`SectionRule::new`].
    pub make: fn(&RuleInputs) -> Rule,
}

impl RuleEntry {
    fn of<R: SectionRule>() -> RuleEntry {
        fn make<R: SectionRule>(inputs: &RuleInputs) -> Rule {
            R::new(inputs).into()
        }
        RuleEntry {
            name: R::NAME,
            summary: R::SUMMARY,
            metric: R::METRIC,
            make: make::<R>,
        }
    }
}

/// The list of rules: `Variant(Type)`, each with its doc comment and, optionally, one `cfg`.
macro_rules! rules {
    ($($(#[doc = $doc:literal])* $(#[cfg($cfg:meta)])? $variant:ident($ty:ty),)+) => {
        /// How a section is chosen: one variant per rule (see the [`rules`](crate::rules) module).
        #[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
        #[serde(rename_all = "snake_case", tag = "rule")]
        pub enum Rule {
            $($(#[doc = $doc])* $(#[cfg($cfg)])? $variant($ty),)+
        }

        $(
            $(#[cfg($cfg)])?
            impl From<$ty> for Rule {
                fn from(r: $ty) -> Rule {
                    Rule::$variant(r)
                }
            }
        )+

        impl Rule {
            /// Every rule, in the list's order.
            #[allow(clippy::vec_init_then_push)] // an entry may be cfg'd out
            pub fn entries() -> Vec<RuleEntry> {
                let mut all = Vec::new();
                $($(#[cfg($cfg)])? all.push(RuleEntry::of::<$ty>());)+
                all
            }

            /// The name users pick this rule by.
            pub fn name(&self) -> &'static str {
                match self {
                    $($(#[cfg($cfg)])? Rule::$variant(_) => <$ty as SectionRule>::NAME,)+
                }
            }

            /// [`SectionRule::decide`].
            pub fn decide(&self, planner: &mut Planner, frame: &Frame) -> Decision {
                match self {
                    $($(#[cfg($cfg)])? Rule::$variant(r) => r.decide(planner, frame),)+
                }
            }

            /// [`SectionRule::refreshed`].
            pub fn refreshed(self, inputs: &RuleInputs) -> Rule {
                match self {
                    $($(#[cfg($cfg)])? Rule::$variant(r) => r.refreshed(inputs).into(),)+
                }
            }

            /// [`SectionRule::MOTION`].
            pub fn plans_motion(&self) -> bool {
                match self {
                    $($(#[cfg($cfg)])? Rule::$variant(_) => <$ty as SectionRule>::MOTION,)+
                }
            }

            /// [`SectionRule::clearance`].
            pub fn clearance(&self) -> Option<Clearance> {
                match self {
                    $($(#[cfg($cfg)])? Rule::$variant(r) => r.clearance(),)+
                }
            }
        }
    };
}

rules! {
    /// Largest total pixel value (Shimada et al.): [`MaxSum`].
    MaxSum(MaxSum),
    /// Smallest share of threat pixels; hover when even the best share is too large (Perez):
    /// [`Threat`].
    Threat(Threat),
    /// The open section nearest the preferred direction; hover when none is open (needs metres):
    /// [`Clearance`].
    Clearance(Clearance),
    /// Motion primitives checked against the depth and a memory of recent frames, the one of most
    /// progress to the goal (needs metres): [`Primitives`].
    Primitives(Primitives),
    /// The test's toy rule: [`toy::Leftmost`].
    #[cfg(test)]
    Leftmost(toy::Leftmost),
}

impl Rule {
    /// The entry named `name`, or an error that lists the known names.
    pub fn entry(name: &str) -> Result<RuleEntry, String> {
        let all = Rule::entries();
        all.iter().find(|e| e.name == name).copied().ok_or_else(|| {
            let known: Vec<_> = all.iter().map(|e| e.name).collect();
            format!("unknown planner `{name}` (known: {})", known.join(", "))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PlannerConfig;

    fn inputs() -> RuleInputs {
        RuleInputs {
            threat_distance: 5.0,
            clearance: Clearance {
                percentile: 0.05,
                deceleration: 6.869036,
                velocity_gain: 2.5,
                reaction: 0.2527163,
                radius: 0.35355338,
                margin: 1.0,
                min_speed: 0.5,
                lookahead: std::f32::consts::FRAC_PI_3,
            },
            primitives: primitives::tests::constants(),
        }
    }

    /// The rules' serialized forms are the ones in the committed result files (their settings and
    /// run identities), byte for byte, and read back.
    #[test]
    fn rules_serialize_as_the_result_files_have_them() {
        let i = inputs();
        for (name, json) in [
            ("paper", r#"{"rule":"max_sum"}"#),
            (
                "perez",
                r#"{"rule":"threat","threshold":5.0,"max_share":0.15}"#,
            ),
            (
                "clearance",
                r#"{"rule":"clearance","percentile":0.05,"deceleration":6.869036,"velocity_gain":2.5,"reaction":0.2527163,"radius":0.35355338,"margin":1.0,"min_speed":0.5,"lookahead":1.0471976}"#,
            ),
        ] {
            let rule = (Rule::entry(name).unwrap().make)(&i);
            assert_eq!(rule.name(), name);
            assert_eq!(serde_json::to_string(&rule).unwrap(), json);
            assert_eq!(serde_json::from_str::<Rule>(json).unwrap(), rule);
        }
        assert_eq!(PlannerConfig::default().rule, Rule::MaxSum(MaxSum {}));
        let e = Rule::entry("vfh").unwrap_err();
        assert!(
            e.contains("`vfh`") && e.contains("paper, perez, clearance"),
            "{e}"
        );
    }

    /// The toy rule of `toy.rs` was added as the crate doc says (its file and one line in the
    /// list): it is in the registry, built by name, serialized under its variant, flown by the
    /// planner, and it reads no metres.
    #[test]
    fn a_rule_added_by_one_file_and_one_entry_is_picked_by_name_and_decides() {
        let entry = Rule::entry("leftmost").unwrap();
        assert!(!entry.metric);
        let rule = (entry.make)(&inputs());
        assert_eq!(rule, Rule::Leftmost(toy::Leftmost { row: 8 }));
        let json = serde_json::to_string(&rule).unwrap();
        assert_eq!(json, r#"{"rule":"leftmost","row":8}"#);
        assert_eq!(serde_json::from_str::<Rule>(&json).unwrap(), rule);
        let mut planner = Planner::new(PlannerConfig {
            rule,
            ..Default::default()
        });
        // An image whose far side is the right: the paper's rule would go right, the toy left.
        let (w, h) = (64, 48);
        let image: Vec<f32> = (0..w * h).map(|i| (i % w) as f32).collect();
        let d = planner.decide(&image, w, h);
        assert_eq!((d.row, d.col, d.hover), (8, 0, false));
        assert!(d.u < w as f32 / 2.0);
        planner.config.rule = Rule::MaxSum(MaxSum {});
        assert_eq!(planner.decide(&image, w, h).col, 16);
        // Refreshing keeps what it is; it has no stopping constants.
        assert_eq!(rule.refreshed(&inputs()), rule);
        assert_eq!(rule.clearance(), None);
    }

    #[test]
    fn the_clearance_rule_is_refreshed_from_new_physics_and_the_others_are_kept() {
        let i = inputs();
        let mut later = i;
        later.clearance.reaction += 0.05;
        later.threat_distance = 9.0;
        let clearance = (Rule::entry("clearance").unwrap().make)(&i);
        assert_eq!(
            clearance.refreshed(&later),
            Rule::Clearance(later.clearance)
        );
        assert_eq!(clearance.clearance(), Some(i.clearance));
        let threat = (Rule::entry("perez").unwrap().make)(&i);
        assert_eq!(threat.refreshed(&later), threat);
        assert!(Rule::entry("clearance").unwrap().metric && !Rule::entry("perez").unwrap().metric);
    }
}
