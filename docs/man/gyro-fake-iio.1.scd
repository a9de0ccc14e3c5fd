gyro-fake-iio(1)

# NAME

gyro-fake-iio - a fake IIO gyro for tests, read through the real libiio

# SYNOPSIS

*gyro-fake-iio* [_OPTIONS_] *--* _COMMAND_ [_ARG_...]

# DESCRIPTION

*gyro-fake-iio* builds an IIO device as the kernel presents one, a sysfs
tree under */sys/bus/iio/devices* and a character-device stand-in (a FIFO)
under */dev*, in a private mount namespace, and runs _COMMAND_ (usually
*gyrod*) beside it. The device streams *sim:* data in the scan layout asked
for, so gyrod's IIO driver runs unchanged through the real libiio local
backend: scan types, scales, mount matrices, timestamps, triggers, buffers
or polled *\_raw* attributes, a split accel device, and faults.

Control lines on *--control* (or standard input) change it while it runs:
*stall* stops its data and *resume* starts it again; *remove* takes the
device away and *restore* brings it back (*restore-unbuffered* without
buffer support, as a re-probed driver may); *stall-accel* and
*resume-accel* do the same to a split accel device; *quit* ends it.

Needs root (mount namespaces); the machine's own /sys and /dev are not
changed.

# OPTIONS

*--name* _NAME_
	Device name (default fake-gyro).

*--label* _LABEL_
	Device label (none by default).

*--parent* _ADDR_
	Bus address of the parent device, e.g. 1-0068 (none by default).

*--sim* _URI_
	What the device measures (default *sim:*); its *rate=* is the device's rate.

*--type* _TYPE_
	The anglvel scan type as the kernel prints it (default le:s16/16>>0).

*--accel-type* _TYPE_
	The accel scan type.

*--scale* _F_
	Anglvel scale, rad/s per LSB.

*--scale-text* _TEXT_
	Write this text as the scale instead (bad sysfs values).

*--per-axis-scale*
	in\_anglvel\_{x,y,z}\_scale instead of in\_anglvel\_scale.

*--offset* _F_
	Anglvel offset, LSB (default 0).

*--mount* _MATRIX_
	Mount matrix 'a, b, c; d, e, f; g, h, i' (sensor to body).

*--mount-attr* _NAME_
	The attribute holding it: in\_anglvel\_mount\_matrix (default),
	mount\_matrix, or '' for none.

*--no-accel*
	No accel channels.

*--temp*
	A temperature channel.

*--no-timestamp*
	No timestamp channel.

*--no-buffer*
	No buffer support: *\_raw* attributes only.

*--fixed-clock*
	No current\_timestamp\_clock: timestamps on CLOCK\_REALTIME.

*--trigger* _NAME_
	Also create a trigger device of this name.

*--rates-available* _TEXT_
	The sampling\_frequency\_available text, e.g. '50 100 200 400' or
	'[10 10 400]' (default: the sim's rate).

*--accel-device* _NAME_
	Put the accel channels on a second device of this name (iio:device1), as
	split IMU drivers do.

*--accel-delay-ms* _MS_
	The *--accel-device*'s scans reach the reader this late.

*--control* _FIFO_
	Read control lines from this FIFO (default: standard input).

*--absent*
	The gyro is not there at start: it appears at the first *restore*.

*--root* _DIR_
	Build the fake under DIR/sys/bus/iio/devices and DIR/dev in the caller's
	mount namespace, for a root of the caller's own (a boot test's).

*--version*, *-h*, *--help*
	The version, or this summary.

# EXIT STATUS

The exit status of _COMMAND_; non-zero with the reason on standard error
when the fake cannot be built.

# EXAMPLES

	gyro-fake-iio --name bmi160 --sim sim:rate=400 -- gyrod --source iio:bmi160

# SEE ALSO

*gyrod*(8), *gyrod.conf*(5) (the *iio:* source), docs/iio.md
