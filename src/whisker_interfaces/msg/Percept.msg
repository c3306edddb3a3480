# A decision of the sequential Bayesian perception node (Lepora et al. 2012, and the
# position-tracking method beyond it).
#
# A percept class is a (shape, position) pair: a hemi-cylinder diameter and a head
# position along the sweep. Null decisions (unforced paradigm, deadline reached before
# any posterior crossed the threshold) are published too, with is_null = true.

std_msgs/Header header

# Decision counter since the node's start or last reset.
uint32 decision_index

# True for a null decision: no class chosen. Class fields below are then -1 / empty / NaN.
bool is_null

# Index into the model's class list, its name ("d50_p07"), and the posterior of it.
int32 class_index
string class_name
float64 probability

# Shape part of the percept: index of the object and its diameter [m].
int32 shape_index
float64 shape_diameter

# Position part of the percept [m]: head position along the sweep at the class centre.
int32 position_index
float64 position

# [m] Continuous position along the sweep at the last whisk used: mean and standard deviation
# of the posterior over positions (summed over shapes; each class spread uniformly over its
# position bin). With the tracking method this is where the head is now; with lepora2012 the
# posterior's mean over the (stationary) evidence. NaN for null decisions.
float64 position_mean
float64 position_std

# [1] Posterior probability of the decided shape summed over all positions (the shape
# marginal). NaN for null decisions.
float64 shape_probability

# [1] Calibrated probability that the decided shape is right: the tracking method maps the
# shape marginal at a free-response stop through the model's confidence map (fitted across
# training sessions at the rule's threshold); otherwise equal to shape_probability. NaN for
# null decisions.
float64 confidence

# Perception method: "tracking" (position-tracking filter, smoothed and tempered likelihoods)
# or "lepora2012" (the paper's stationary update of eq. 5 likelihoods).
string method

# Number of whisks whose evidence was used for this decision.
uint32 whisks_used

# Stopping rule in force: "interrogation" or "free_response".
string paradigm

# [1] Posterior threshold (free response), whisks (interrogation) or deadline in whisks.
float64 threshold
uint32 interrogation_whisks
uint32 deadline_whisks

# True: at the deadline the MAP class is chosen (forced). False: null decision (unforced).
bool forced

# Simulation time of the first and last whisk used.
builtin_interfaces/Time evidence_start
builtin_interfaces/Time evidence_end
