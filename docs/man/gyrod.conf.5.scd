gyrod.conf(5)

# NAME

gyrod.conf - gyrod's configuration file

# SYNOPSIS

_/etc/gyrod/gyrod.conf_, _/etc/gyrod/gyrod.conf.d/\*.conf_

# DESCRIPTION

One setting per line, *key = value*. The keys are *gyrod*(8)'s long options
without the leading dashes; *#* starts a comment; blank lines are skipped.
*source* repeats, one device each; every other key may be given once (a key
given twice is an error that names it). A flag (*no-cnn*, *gpio-required*,
*verbose*) takes *true* or *false*. Every value is range-checked as the option
is, and an error names file:line. Options on the command line win over the
file, and a *--source* there replaces the file's sources.

Drop-ins: after the file, every _\*.conf_ in the directory of its name plus
*.d* (_/etc/gyrod/gyrod.conf.d/_) is read in name order, as systemd and
chrony's *sourcedir* do. Each is a file of the same format with its own
file:line errors; a value in a later one wins over an earlier one and over
the main file, and *source* lines add up. Names that do not end in *.conf*,
or start with a dot, are skipped; one that is not a regular file is an
error. A package or a provisioning tool drops a file there instead of
editing the conffile.

There is no default source. With none in the files or on the command line
gyrod refuses to start and names the file; *source = sim:* asks for the
simulated device.
*gyrod --print-config* prints the effective configuration in this format,
each value followed by its origin (*# /etc/gyrod/gyrod.conf.d/10-imu.conf:3*,
*# command line*, *# default*), and *systemctl reload gyrod* (SIGHUP) reads
the files again.

# KEYS

*source* = _URI_
	A device (*gyrod*(8), SOURCES). Repeatable.

*virtual* = _NAME_=_DEV1_,_DEV2_,...[,weights=auto|equal], *array-fault-sigmas* = _N_
	A virtual device over member devices (*gyrod*(8)). Repeatable.

*socket* = _PATH_, *socket-group* = _GROUP_, *state-dir* = _DIR_
	Where gyrod serves and keeps its state.

*calib-window* = _S_, *target-sigma* = _RAD/S_, *max-bias* = _RAD/S_
	The first estimate's still time, when refining stops, and the sanity limit
	on a bias.

*transient-sigmas* = _SIGMAS_, *transient-tau* = _S_, *transient-settle* = _S_, *early-offset-probability* = _P_, *offset-in-progress-probability* = _P_, *settling-shape-sigmas* = _Z_, *settling-shape-possible-sigmas* = _Z_
	The power-on transient the calibrator models (0 sigmas: none), when
	settling of any shape is over, how likely the early data hold more, and
	how likely that is still on before the settle point, until the device's
	boots tell, and how far the boots' settling must stand from the
	exponential before the transient takes the shape they show, and from how far
	the sigma takes that shape in part.

*noise-density* = _N_, *bias-instability* = _B_, *rrw* = _K_
	The gyro's noise model (0: from the source, the history, or learned).

*repeatability* = _RAD/S_, *spread-flat-below-noise* = _BOOL_, *history-boots* = _N_
	The prior: the turn-on spread assumed at the second boot (every boot after
	updates it), whether the learned spread's prior is flat below the boots'
	own noise (gyrod(8)), and the boots remembered.

*state-write-interval* = _S_, *state-retry-interval* = _S_
	How often a state file is written in steady state, and retried on failure.

*no-data-timeout* = _S_
	Silence that puts a device in state no-data.

*max-clients* = _N_, *client-queue* = _S_, *client-stall-timeout* = _S_, *client-idle-drop* = _S_
	Client limits (*gyrod-protocol*(7), CLIENT LIMITS).

*clock-step* = _S_
	The clock-offset change that sends watchers a CLOCK line.

*weights* = _FILE_, *no-cnn* = _BOOL_
	The CNN weight file, or the classical estimator only.

*rt-priority* = _N_
	SCHED_FIFO priority with locked memory (0: off).

*gpio-led*, *gpio-button*, *gpio-stationary* = _LINE_; *gpio-debounce* = _S_; *gpio-required* = _BOOL_
	GPIO: CHIP:OFFSET or a line name, *!* for active-low.

*verbose* = _BOOL_, *debug* = _CATEGORIES_
	Debug lines from every module, or from daemon, server, state, gpio, iio,
	phone, file.

# RELOAD

A reload applies these keys: source, virtual and array-fault-sigmas (devices
and virtual devices are added, removed or restarted); for the devices that
start from then on, calib-window, noise-density, bias-instability, rrw,
max-bias, target-sigma, transient-sigmas, transient-tau, transient-settle,
early-offset-probability, offset-in-progress-probability,
settling-shape-sigmas, settling-shape-possible-sigmas, repeatability,
spread-flat-below-noise and history-boots; and at once
no-data-timeout, state-write-interval, verbose and debug.

These keys take effect at the next start, and a reload that changes one says so
(*needs_restart*): socket, socket-group, state-dir, max-clients, client-queue,
client-stall-timeout, client-idle-drop, clock-step, state-retry-interval,
rt-priority, gpio-led, gpio-button, gpio-stationary, gpio-debounce,
gpio-required, weights and no-cnn.

# EXAMPLE

```
# The board's two IMUs, and a phone on USB.
source = iio:bmi160
source = iio:lsm6dsx
source = serial:/dev/serial/by-id/usb-Google_Pixel_7_1A2B3C-if00,115200,format=hyperimu
calib-window = 1.0
gpio-led = gpiochip0:17
```

# SEE ALSO

*gyrod*(8), *gyroctl*(1)
