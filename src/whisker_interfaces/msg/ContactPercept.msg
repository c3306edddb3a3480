# A contact percept of the template classifier (Evans et al. 2010): where along the
# whisker the object touched and how fast it was moving.

std_msgs/Header header

# [m] Radial distance of the contact from the whisker base: the winning template's value
# (estimator "nearest", the paper's), or refined between the neighbouring templates
# (estimator "interpolated", continuous).
float64 radial_distance

# [m/s] Speed of the object at contact (as radial_distance, by the estimator).
float64 speed

# How radial_distance and speed were estimated: "nearest" or "interpolated".
string estimator

# Index of the winning template and the template set it belongs to ("26x101", ...).
uint32 template_index
string template_set

# [V^2] Sum of squared errors between the aligned trial and the winning template.
float64 sse

# Simulation time of the deflection peak the trial was aligned to.
builtin_interfaces/Time peak_time
