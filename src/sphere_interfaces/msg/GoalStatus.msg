# What the planner is doing about one goal (topic ~/goal_status: reliable, transient local,
# depth 1; published at each change and at 1 Hz while a goal is active).

# stamp: when this report was made (planner clock); frame_id: the goal's frame
std_msgs/Header header

# The planner's id of the goal: 1, 2, 3, ... in the order goals arrive (topic and action
# alike); 0 before the first goal.
uint64 goal_id
# The goal's own header, echoed: its stamp and frame_id as the client sent them.
builtin_interfaces/Time goal_stamp
string goal_frame_id
# "topic" (goal_path) or "action" (follow_path)
string source

# waiting (for odometry, or for the ball to come to rest after a preemption), planning,
# executing, then one of the final states: succeeded, aborted, rejected, canceled, preempted.
string state
string message
bool active

# fraction of the plan's time elapsed [0, 1]
float64 progress
# distance from the ball's contact point to the goal's last point [m] (NaN before odometry)
float64 distance_to_goal
# duration of the goal's plan [s] (0 until it is planned)
float64 plan_duration
