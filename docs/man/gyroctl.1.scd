gyroctl(1)

# NAME

gyroctl - watch and control gyrod

# SYNOPSIS

*gyroctl* [*--socket* _PATH_] [*--json*] _COMMAND_ [_OPTIONS_]

# DESCRIPTION

*gyroctl* talks to *gyrod*(8) over its Unix socket (*gyrod-protocol*(7)).

# OPTIONS

*-h*, *--help*
	Print the options (of a command, after it) and exit.

*--version*
	Print the version and exit.

*--socket* _PATH_
	gyrod's socket (default /run/gyrod/gyrod.sock).

*--json*
	Print the protocol's lines as they come instead of text.

# COMMANDS

*watch* [*--rate* _HZ_] [*--raw*] [*--device* _ID_] [*--count* _N_] [*--seconds* _S_]
	Stream corrected rates with the bias and its sigma, and the state changes.
	*--rate* averages to that many lines per second; *--raw* adds the
	uncorrected rate; *--count* and *--seconds* stop after that many lines or
	that long.

*record* *-o* _FILE_ [*--device* _ID_] [*--seconds* _S_]
	Write what gyrod receives from a device, before any of its checks, as a
	CSV that *file:* replays sample for sample: *t_ns*, the gyro (rad/s, body
	frame), and the accel (m/s^2) and temperature (degC) when the device has
	them, every digit kept. *--device* is needed when gyrod serves several
	devices; *-o -* writes to standard output; it stops after _S_ seconds or at
	Ctrl-C. Exit 1 when records were lost because it read too slowly.

*status* [*--device* _ID_]
	gyrod's and each device's status: state, method, bias and sigma, rates,
	counters, and why a device has no data.

*devices*
	The devices, their sources and rates.

*recalibrate* [*--device* _ID_]
	Calibration starts again at the next stillness.

*reload*
	gyrod reads its configuration again and applies it (as SIGHUP does); the
	reply says which devices were added, removed, restarted or left, and which
	settings wait for a restart.

*wait* [*--device* _ID_] [*--state* _STATE_] [*--timeout* _S_]
	Wait until every device (or _ID_) is in _STATE_; *calibrated* (the
	default) is also reached by moving and tracking, which follow it.
	*--timeout* gives up after _S_ seconds (default 60, 0 never). For units:
	*gyrod-wait-calibrated.service* runs it before *gyrod-calibrated.target*.

*state* *show* [*--device* _ID_]
	The calibration gyrod keeps for each device: its state file, bias and
	sigma, method, boots remembered and when it was saved.

*state* *export* [*--device* _ID_] [*--output*|*-o* _FILE_]
	The stored calibration as JSON (the state file's object, with its
	checksum): one device's object with *--device*, else *{"devices":[...]}*.
	For factory provisioning and for moving a sensor to another board.

*state* *import* [*--device* _ID_] [_FILE_]
	Store a calibration (an export, or *{"bias_rad_s":[x,y,z],"sigma_rad_s":[x,y,z]}*
	in rad/s) from _FILE_ or standard input (*-*). gyrod serves it at once as
	the device's prior and keeps it across restarts. *--device* puts it onto
	another device than the one it names. An implausible bias, a bad checksum
	or an unknown device is refused (exit 1), and nothing changes.

*state* *forget* [*--device* _ID_]
	Drop the stored calibration of the device (default: every device): the
	file is kept aside as _ID.state.forgotten_, and the device calibrates from
	scratch at its next stillness. For a swapped sensor.

# EXIT STATUS

0: done (for *wait*: the state is reached). 1: gyrod refused the request, or
*wait* timed out. 2: gyrod could not be reached, or *wait* was given a device
gyrod does not know.

# EXAMPLES

```
gyroctl watch --rate 5
gyroctl --json status
gyroctl wait --timeout 30 && start-navigation
gyroctl state export --device iio-bmi160 -o bmi160.json
gyroctl state import --device iio-bmi160 bmi160.json
```

# SEE ALSO

*gyrod*(8), *gyrod.conf*(5), *gyrod-protocol*(7)
