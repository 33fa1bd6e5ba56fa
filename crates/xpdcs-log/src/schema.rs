//! The topics of a run log and their jsonschemas: one place for the writer (this crate), the
//! reader (`xpdcs report`) and the independent check in CI.

/// A topic: (name, schema name, jsonschema).
pub type Topic = (&'static str, &'static str, &'static str);

/// Per sampling instant: true and measured joint states.
pub const JOINT_STATES: Topic = (
    "/joint_states",
    "xpdcs.JointStates",
    r#"{"type":"object","properties":{"timestamp":{"type":"number","description":"virtual time of the message, s from the first sample"},"cycle":{"type":"integer"},"name":{"type":"array","items":{"type":"string"}},"position":{"type":"array","items":{"type":"number"}},"velocity":{"type":"array","items":{"type":"number"}},"measured_position":{"type":"array","items":{"type":"number"}},"measured_velocity":{"type":"array","items":{"type":"number"}}},"required":["timestamp","cycle","name","position","velocity","measured_position","measured_velocity"]}"#,
);

pub const REFERENCE: Topic = (
    "/reference",
    "xpdcs.Reference",
    r#"{"type":"object","properties":{"timestamp":{"type":"number","description":"virtual time of the message, s from the first sample"},"position":{"type":"object","additionalProperties":{"type":"number"}},"velocity":{"type":"object","additionalProperties":{"type":"number"}}},"required":["timestamp","position","velocity"]}"#,
);

pub const TRACKING_ERROR: Topic = (
    "/tracking_error",
    "xpdcs.TrackingError",
    r#"{"type":"object","properties":{"timestamp":{"type":"number","description":"virtual time of the message, s from the first sample"}},"required":["timestamp"],"description":"q - q_d per joint, rad","additionalProperties":{"type":"number"}}"#,
);

pub const TORQUE: Topic = (
    "/torque",
    "xpdcs.Torque",
    r#"{"type":"object","description":"per joint at the sampling instant: the command the drive holds, the torque it puts on the link, the cycle whose sample the command was computed from, and the delay from that sample to the command's application, s (null before the first command)","properties":{"timestamp":{"type":"number","description":"virtual time of the message, s from the first sample"},"commanded":{"type":"object","additionalProperties":{"type":"number"}},"applied":{"type":"object","additionalProperties":{"type":"number"}},"command_cycle":{"type":"object","additionalProperties":{"type":["integer","null"]}},"apply_delay_s":{"type":"object","additionalProperties":{"type":["number","null"]}}},"required":["timestamp","commanded","applied","command_cycle","apply_delay_s"]}"#,
);

pub const CYCLE: Topic = (
    "/sched/cycle",
    "xpdcs.Cycle",
    r#"{"type":"object","description":"one sampling period: commands applied in it (and how many of those were late, i.e. after the sample that followed their own), and with realtime pacing the release jitter and whether the period's events finished after its end in wall time","properties":{"timestamp":{"type":"number","description":"virtual time of the message, s from the first sample"},"cycle":{"type":"integer"},"commands_applied":{"type":"integer"},"late_commands":{"type":"integer"},"release_jitter_s":{"type":"number"},"overrun":{"type":"boolean"}},"required":["timestamp","cycle","commands_applied","late_commands","release_jitter_s","overrun"]}"#,
);

pub const TF: Topic = (
    "/tf",
    "foxglove.FrameTransforms",
    r#"{"type":"object","properties":{"transforms":{"type":"array","items":{"type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}},"required":["sec","nsec"]},"parent_frame_id":{"type":"string"},"child_frame_id":{"type":"string"},"translation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}},"required":["x","y","z"]},"rotation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}},"required":["x","y","z","w"]}},"required":["timestamp","parent_frame_id","child_frame_id","translation","rotation"]}}},"required":["transforms"]}"#,
);

/// Transforms of frames welded to their parent, once at the first sample.
pub const TF_STATIC: Topic = (
    "/tf_static",
    "foxglove.FrameTransforms",
    r#"{"type":"object","properties":{"transforms":{"type":"array","items":{"type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}},"required":["sec","nsec"]},"parent_frame_id":{"type":"string"},"child_frame_id":{"type":"string"},"translation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}},"required":["x","y","z"]},"rotation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}},"required":["x","y","z","w"]}},"required":["timestamp","parent_frame_id","child_frame_id","translation","rotation"]}}},"required":["transforms"]}"#,
);

pub const PARAMS: Topic = (
    "/anlct/params",
    "xpdcs.AnlctParams",
    r#"{"type":"object","description":"ANLCT's estimates after one evaluation of the law; what each element of theta is, is the channel's metadata 'layout'","properties":{"timestamp":{"type":"number","description":"virtual time of the message, s from the first sample"},"cycle":{"type":"integer"},"theta":{"type":"array","items":{"type":"number"}}},"required":["timestamp","cycle","theta"]}"#,
);

pub const MESSAGES: Topic = (
    "/net/messages",
    "xpdcs.Message",
    r#"{"type":"object","description":"one message of a logical channel, when its receiving process took it. Virtual (emulated) times, s from the first sample: sent (the sender's output), each hop's transfer, delivered; emulated_s = delivered - sent. host_s: the emulator's own wall-clock transport time through iceoryx2, end to end and per hop (a different clock, never mixed with the emulated one)","properties":{"timestamp":{"type":"number","description":"virtual time of the message, s from the first sample"},"channel":{"type":"string"},"seq":{"type":"integer"},"cycle":{"type":"integer"},"sent_s":{"type":"number"},"delivered_s":{"type":"number"},"emulated_s":{"type":"number"},"host_s":{"type":"number"},"hops":{"type":"array","items":{"type":"object","properties":{"link":{"type":"string"},"start_s":{"type":"number"},"end_s":{"type":"number"},"host_s":{"type":"number"}},"required":["link","start_s","end_s","host_s"]}}},"required":["timestamp","channel","seq","cycle","sent_s","delivered_s","emulated_s","host_s","hops"]}"#,
);

pub const LATENCY: Topic = (
    "/net/latency",
    "xpdcs.ChannelLatency",
    r#"{"type":"object","description":"one logical channel over the run: the static model's latency (predicted_s), the emulated latency's distribution (virtual time), and the emulator's own wall-clock transport latency (host_*), s","properties":{"timestamp":{"type":"number","description":"virtual time of the message, s from the first sample"},"channel":{"type":"string"},"messages":{"type":"integer"},"overwritten":{"type":"integer"},"predicted_s":{"type":"number"},"emulated_p50_s":{"type":"number"},"emulated_p99_s":{"type":"number"},"emulated_max_s":{"type":"number"},"host_p50_s":{"type":"number"},"host_p99_s":{"type":"number"},"host_max_s":{"type":"number"}},"required":["timestamp","channel","messages","overwritten","predicted_s","emulated_p50_s","emulated_p99_s","emulated_max_s","host_p50_s","host_p99_s","host_max_s"]}"#,
);

pub const LINKS: Topic = (
    "/net/links",
    "xpdcs.LinkUse",
    r#"{"type":"object","description":"one link direction over the run: messages carried, the fraction of virtual time it was transferring (utilisation), and the emulator's wall-clock time per hop through iceoryx2 (host_*), s","properties":{"timestamp":{"type":"number","description":"virtual time of the message, s from the first sample"},"link":{"type":"string"},"messages":{"type":"integer"},"utilisation":{"type":"number"},"host_p50_s":{"type":"number"},"host_p99_s":{"type":"number"},"host_max_s":{"type":"number"}},"required":["timestamp","link","messages","utilisation","host_p50_s","host_p99_s","host_max_s"]}"#,
);

pub const NODES: Topic = (
    "/net/nodes",
    "xpdcs.NodeUse",
    r#"{"type":"object","description":"one transputer over the run: the fraction of virtual time its CPU was busy, and the time its processes spent blocked in outputs waiting for a receiver or a busy link, s","properties":{"timestamp":{"type":"number","description":"virtual time of the message, s from the first sample"},"name":{"type":"string"},"cpu_busy":{"type":"number"},"blocked_s":{"type":"number"}},"required":["timestamp","name","cpu_busy","blocked_s"]}"#,
);

pub const RUN_END: Topic = (
    "/run/end",
    "xpdcs.RunEnd",
    r#"{"type":"object","description":"what only the end of the run knows: wall time, the static model's slack and whether its cycle fits, the achieved control rate (commands applied per second and joint), samples the law never used and those a blocked sampler skipped, the fingerprint, the deadlock (null, or its time, cycle and wait-for cycle) per joint the predicted, median and largest delay from sample to application, s, the commands saturated at the effort limit and the states the controller's missing-input policy stood in for, the outcome (completed, safe-stop, deadlock), the faults (as on /faults) and the safety monitors' actions (as on /safety)","properties":{"timestamp":{"type":"number","description":"virtual time of the message, s from the first sample"},"saturated_commands":{"type":"array","items":{"type":"integer"}},"stale_states":{"type":"array","items":{"type":"integer"}},"outcome":{"type":"string","enum":["completed","safe-stop","deadlock","diverged","interrupted","failed"]},"faults":{"type":"array","items":{"type":"object"}},"safety":{"type":"array","items":{"type":"object"}},"wall_s":{"type":"number"},"realtime_factor":{"type":"number"},"slack_s":{"type":["number","null"]},"predicted_fits":{"type":"boolean"},"achieved_rate_hz":{"type":"number"},"unused_samples":{"type":"integer"},"skipped_samples":{"type":"integer"},"trajectory_fnv1a":{"type":"string"},"deadlock":{"type":["object","null"],"properties":{"time_s":{"type":"number"},"cycle":{"type":"integer"},"waits":{"type":"array","items":{"type":"object","properties":{"node":{"type":"string"},"process":{"type":"string"},"waits_for":{"type":"string"},"channel":{"type":"string"}},"required":["node","process","waits_for","channel"]}}},"required":["time_s","cycle","waits"]},"apply_s":{"type":"array","items":{"type":"array","items":{"type":"number"}}}},"required":["timestamp","wall_s","realtime_factor","slack_s","predicted_fits","achieved_rate_hz","unused_samples","skipped_samples","trajectory_fnv1a","deadlock","apply_s","saturated_commands","stale_states","outcome","faults","safety"]}"#,
);

pub const ROBOT_DESCRIPTION: Topic = (
    "/robot_description",
    "std_msgs/String",
    r#"{"type":"object","properties":{"data":{"type":"string"}},"required":["data"]}"#,
);

pub const FAULTS: Topic = (
    "/faults",
    "xpdcs.Fault",
    r#"{"type":"object","description":"one fault of the experiment's schedule, at its start and at its end (log time = that instant; a fault to the end of the run ends with the run): its kind, what it strikes (a link direction, a node or a joint), its window, s (until_s null: to the end), and at the end the messages, samples or events it struck","properties":{"timestamp":{"type":"number","description":"virtual time of the message, s from the first sample"},"event":{"type":"string","enum":["start","end"]},"kind":{"type":"string"},"target":{"type":"string"},"from_s":{"type":"number"},"until_s":{"type":["number","null"]},"affected":{"type":"integer"}},"required":["timestamp","event","kind","target","from_s","until_s","affected"]}"#,
);

pub const SAFETY: Topic = (
    "/safety",
    "xpdcs.SafetyAction",
    r#"{"type":"object","description":"one action of an actuator's safety monitor (log time = its instant): the node and joint, the event (watchdog, command-resumed, position-limit, velocity-limit, invalid-command), the action (hold, zero, brake, safe-stop, resume), and the value that tripped it (rad, rad/s; for the watchdog and a resumption the age of the last command, s; 0 when it was not finite)","properties":{"timestamp":{"type":"number","description":"virtual time of the message, s from the first sample"},"time_s":{"type":"number"},"node":{"type":"string"},"joint":{"type":"string"},"event":{"type":"string"},"action":{"type":"string"},"value":{"type":"number"}},"required":["timestamp","time_s","node","joint","event","action","value"]}"#,
);

/// Topics whose schema is a well-known one, written exactly as it defines them (no
/// `timestamp` of ours).
pub const WELL_KNOWN: [&str; 3] = [TF.0, TF_STATIC.0, ROBOT_DESCRIPTION.0];

/// Topics written at the end of a run from its summary, each message at its own instant.
pub const EVENTS: [Topic; 2] = [FAULTS, SAFETY];

/// The topics written once at the end of a run, from the run's summary.
pub const END_OF_RUN: [Topic; 4] = [LATENCY, LINKS, NODES, RUN_END];
