# Begin or end of one exploratory procedure (EP) in a tactile exploration trial.
# Published on /tactile/ep_event, once when an EP starts and once when it ends.

# stamp: time of the event on the recording clock; frame_id: unused (empty).
std_msgs/Header header

# EP name: swing shake tap_table tap_cavity squeeze slide (anything else is transit).
string ep

# "begin" or "end".
string kind

# Position of this EP in the trial's schedule, 0-based; begin and end of one EP share it.
uint32 index

# The EP's parameters as one JSON object, e.g. {"amplitude_deg": 24.1, "duration_s": 6.0}.
string params_json
