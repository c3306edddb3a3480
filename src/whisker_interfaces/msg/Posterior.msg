# The posterior over percept classes, published after every whisk. With the tracking method
# it is the posterior at the head's current position (moved with the head between whisks).

std_msgs/Header header

# Decision counter (matches Percept.decision_index of the decision this belongs to).
uint32 decision_index

# Whisks integrated into this posterior so far in the current decision.
uint32 whisks

# Index of the whisk cycle (WhiskCycle.index) that produced the latest update.
uint32 whisk_index

# Percept class names, in model order.
string[] class_names

# [1] Posterior probability of each class; sums to 1.
float64[] probabilities

# [1] Log-likelihood of the latest whisk for each class, as the method integrates it:
# lepora2012, the mean over samples and channels (eq. 5); tracking, the temperature times the
# sum over samples and channels of the smoothed histograms' log-probabilities.
float64[] log_likelihoods
