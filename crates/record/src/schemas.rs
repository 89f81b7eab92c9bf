//! Our own JSON schemas (`jsonschema` encoding, JSON messages), for the messages Foxglove has no
//! well-known schema for.

/// `simrun.PlannerDecision` on `/planner/decision`.
pub const DECISION_NAME: &str = "simrun.PlannerDecision";
pub const DECISION_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "simrun.PlannerDecision",
  "description": "The overlapped-section planner's choice for one control tick",
  "type": "object",
  "properties": {
    "time": {"type": "number", "description": "simulation time (s)"},
    "row": {"type": "integer", "minimum": 0, "description": "chosen section row"},
    "col": {"type": "integer", "minimum": 0, "description": "chosen section column"},
    "u": {"type": "number", "description": "section centre, pixels right"},
    "v": {"type": "number", "description": "section centre, pixels down"},
    "score": {"type": "number", "description": "pixel sum (MaxSum) or threat share (Threat)"},
    "centre": {"type": "boolean", "description": "the centre section: fly towards the goal"},
    "hover": {"type": "boolean", "description": "no safe section: hover and yaw"},
    "section": {
      "type": "object",
      "description": "chosen section in pixels, [x0, x1) x [y0, y1)",
      "properties": {
        "x0": {"type": "integer"}, "y0": {"type": "integer"},
        "x1": {"type": "integer"}, "y1": {"type": "integer"}
      },
      "required": ["x0", "y0", "x1", "y1"]
    }
  },
  "required": ["time", "row", "col", "u", "v", "score", "centre", "hover", "section"]
}"#;

/// `simrun.DroneState` on `/drone/state`.
pub const STATE_NAME: &str = "simrun.DroneState";
pub const STATE_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "simrun.DroneState",
  "description": "The drone's rigid-body state at a control tick (world frame unless noted)",
  "type": "object",
  "properties": {
    "time": {"type": "number", "description": "simulation time (s)"},
    "position": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
    "velocity": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
    "speed": {"type": "number", "description": "|velocity| (m/s)"},
    "yaw": {"type": "number", "description": "heading, rad from world x, counter-clockwise"},
    "body_rates": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3,
                   "description": "body-frame angular velocity (rad/s)"},
    "rotor_thrust": {"type": "array", "items": {"type": "number"}, "minItems": 4, "maxItems": 4,
                     "description": "thrust of each rotor (N)"}
  },
  "required": ["time", "position", "velocity", "speed", "yaw", "body_rates", "rotor_thrust"]
}"#;

/// `simrun.Outcome` on `/outcome`: the harness's flight record, passed through as JSON.
pub const OUTCOME_NAME: &str = "simrun.Outcome";
pub const OUTCOME_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "simrun.Outcome",
  "description": "How the flight ended: the harness's flight record (only `outcome` is required)",
  "type": "object",
  "properties": {
    "outcome": {"type": "string", "enum": ["reached", "collision", "timeout"]},
    "index": {"type": "integer"},
    "world_seed": {"type": "integer"},
    "start": {"type": "array", "items": {"type": "number"}},
    "goal": {"type": "array", "items": {"type": "number"}},
    "altitude": {"type": "number"},
    "distance": {"type": "number"},
    "time": {"type": "number", "description": "flight time (s)"},
    "path_length": {"type": "number"},
    "min_clearance": {"type": "number"},
    "decisions": {"type": "integer"},
    "avoidance_decisions": {"type": "integer"},
    "collision": {
      "type": ["object", "null"],
      "properties": {
        "time": {"type": "number"},
        "position": {"type": "array", "items": {"type": "number"}},
        "speed": {"type": "number"},
        "kind": {"type": "string"}
      }
    }
  },
  "required": ["outcome"]
}"#;
