gyro-eval(1)

# NAME

gyro-eval - bias RMSE against window length, in the form of the method paper's Table I

# SYNOPSIS

*gyro-eval* [*--methods* _M_...] [*--windows* _T_...] [*--json*] _RECORDING_...

*gyro-eval* *--sim* _N_ [*--sim-source* _URI_] [*--sim-seconds* _S_] ...

# DESCRIPTION

*gyro-eval* scores gyrod's bias estimators on still recordings (CSV, as
*file:* reads them) or on simulated boots of one device. For each window
length T it estimates the bias from the first T seconds with each method and
compares it with the label (the mean of the whole recording, or of its first
*--label-seconds*; a simulated boot's true bias). It prints the RMSE per
method and T, the ratio γ against the plain mean, and the heading drift a
residual bias gives over *--drift-horizon*. For the methods gyrod serves
(kalman, fused), also how often the error was within 1 and 3 of the sigma
served, and the time from power-up to *calibrated*. A window in which
gyrod's detector never saw the platform still (motion, a vibration or a
glitch sample throughout) leaves gyrod serving only the prior, told by its
sigma; when kalman or fused is scored, such windows are left out of every
method's score at that T and counted (*no still*), so γ compares estimates
on the same windows.

# OPTIONS

_RECORDING_...
	CSV recordings; in boot order with *--prior-boots*.

*--methods* _M_...
	The estimators: *mean* (the window mean), *median* (per axis), *huber*
	(a Huber M-estimate), *kalman* (what gyrod serves without the CNN: its
	calibrator run on the window from power-up, with the prior), *cnn* (the
	CNN on the window) and *fused* (what gyrod serves: the same with the CNN).
	With *--prior-boots*, each boot's prior is what gyrod would keep: the
	earlier boots' labels, and the power-on transient its calibrator measured
	in each of them.
	Default: mean median huber kalman.

*--windows* _T_...
	Window lengths T in seconds (default 1 3 6 10).

*--weights* _FILE_
	The CNN weight file for cnn and fused (default: the installed one).

*--sim* _N_
	Evaluate N simulated boots of one device instead of files. The calibrator
	is told the device's bias instability and rate random walk, as gyrod's
	*sim:* source tells it.

*--sim-seconds* _S_
	Length of each simulated boot (default 120).

*--sim-source* _URI_
	The *sim:* URI of the simulated device; *boot=* is set per boot.

*--sim-label-mean*
	Score simulated boots against their long-window mean, as files are, not
	against the truth.

*--label-seconds* _S_
	The label is the mean of the first S seconds (default: the whole recording).

*--prior-boots* _K_
	Give each boot the prior the K boots before it would leave in gyrod's state.

*--min-prior-boots* _K_
	Score only boots with at least K earlier ones.

*--repeatability* _R_
	With *--prior-boots*: the turn-on bias spread assumed at a device's
	second boot, then learned from its boots, as *gyrod*(8)'s
	*--repeatability* (rad/s, 1e-6 to 1; default 0.005). Without
	*--prior-boots* it is an error.

*--drift-horizon* _S_
	Heading drift: the corrected rate integrated this long after each window
	(default 60).

*--bias-instability* _B_
	The recordings' bias instability B (rad/s), as gyrod's
	*--bias-instability*: the sigma's floor and the bias's wander. Without it,
	the assumed 3e-5.

*--bias-instability-from-others*
	Leave one recording out: each recording's B is the median of the other
	recordings' Allan fits (an axis whose B term the fit drops counts as no
	measurement), as a device of the same kind would be told it. Needs two or
	more recordings, and no *--sim*, *--array* or *--bias-instability*.

*--array*
	The recordings are simultaneous members of one array: score the virtual
	gyro (weighted members) beside a single IMU.

*--plot* _FILE_
	Also draw RMSE and heading drift against T (log-log) into this SVG file.

*--convergence* _FILE_ _RECORDING_
	Draw the bias gyrod serves ± sigma over RECORDING, still spans shaded,
	into the SVG FILE, and exit.

*--json*
	One JSON object instead of the table: per protocol, method and T the
	cell (*rmse_mrad_s*, *gamma_pct*, *equiv_s*, *windows*, *drift_deg*,
	*windows_without_still*, and
	for kalman and fused *within_1sigma* and *within_3sigma*, the share of
	axis errors within the sigma served; with more than one axis scored,
	*worst_axis*, the axis the sigma covers worst (*recording*, its index
	among the recordings from 0, *axis* x, y or z, and its two shares),
	and *others_within_1sigma* and *others_within_3sigma*, the shares of
	all other axes: one axis whose bias walks against the whole recording's
	mean tells apart from a sigma too narrow everywhere), and
	*time_to_calibrated* per served method (*mean_s*, *max_s*, *boots*,
	*calibrated*).

*--version*, *-h*, *--help*
	The version, or this summary.

# EXIT STATUS

0 done. Anything else is a failure, its reason on standard error: a
recording, weight file or output that cannot be used, or a usage error
(the code CLI11 gives it).

# SEE ALSO

*gyro-sim*(1), *gyro-train*(1), *gyro-allan*(1), *gyrod*(8)
