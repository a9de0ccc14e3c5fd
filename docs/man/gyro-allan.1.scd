gyro-allan(1)

# NAME

gyro-allan - Allan deviation and IEEE-952 noise terms of a still recording

# SYNOPSIS

*gyro-allan* [*--json*] [*--per-decade* _N_] _RECORDING_

*gyro-allan* *--sim* _URI_ [*--seconds* _S_] [*--json*]

# DESCRIPTION

*gyro-allan* computes the overlapping Allan deviation of each gyro axis of a
still recording (CSV, as *file:* reads it) and fits the IEEE Std 952 terms
gyrod's estimator and detector are tuned with: the angle random walk N
(rad/s/√Hz, the *noise-density* key of *gyrod.conf*(5)), the bias
instability B (rad/s, *bias-instability*) and the rate random walk K
(rad/s/√s, *rrw*). Pass the figures to gyrod when a device's data sheet is
missing or wrong.

# OPTIONS

_RECORDING_
	A CSV recording of a still gyro.

*--sim* _URI_
	Simulate instead, e.g. *sim:noise=2e-3,bi=1e-4*: the fit should find the
	terms the simulation was given.

*--seconds* _S_
	Length of the simulated record (default 600).

*--per-decade* _N_
	Cluster sizes per decade of averaging time (default 10).

*--json*
	One JSON object: the curve per axis and the fitted terms.

*--version*, *-h*, *--help*
	The version, or this summary.

# EXIT STATUS

0 done. Anything else is a failure, its reason on standard error: a
recording, weight file or output that cannot be used, or a usage error
(the code CLI11 gives it).

# SEE ALSO

*gyro-eval*(1), *gyrod.conf*(5)
