gyroctl(1)

# NAME

gyroctl - watch and control gyrod

# SYNOPSIS

*gyroctl* [*--socket* _PATH_] [*--json*] _COMMAND_ [_OPTIONS_]

# DESCRIPTION

*gyroctl* talks to *gyrod*(8) over its Unix socket (*gyrod-protocol*(7)).
Without *--json* every command prints text for people, in a stable layout
(figures in mrad/s, one unit per line); with *--json* it prints exactly the
command's answer for programs, one JSON document or JSON lines, and nothing
else, as *chronyc -c* does for chronyc.

A connection to a socket-activated gyrod is what starts it, so *gyroctl*
waits up to 15 s for gyrod's first line before it gives up (exit 2).

# OPTIONS

*-h*, *--help*
	Print the options (of a command, after it) and exit.

*--version*
	Print the version and exit.

*--socket* _PATH_
	gyrod's socket (default /run/gyrod/gyrod.sock).

*--json*
	Print the answer as JSON: *status*, *devices*, *recalibrate* and *reload*
	the reply line (STATUS, DEVICES, RECALIBRATE, RELOAD); *watch* RATE and
	DEVICE lines; *wait* one WAIT object (*reached*, *state*, *message*);
	*state show* one object per device; *state export* the file that *state
	import* takes back; *state import* and *state forget* an IMPORT or FORGET
	object. A refused request prints its ERROR line.

# COMMANDS

*watch* [*--rate* _HZ_] [*--raw*] [*--device* _ID_] [*--count* _N_] [*--seconds* _S_]
	Stream corrected rates with the bias and its sigma, and the state changes.
	*--rate* averages to that many lines per second (a number above 0);
	*--raw* adds the uncorrected rate; *--count* (1 or more) and *--seconds*
	(above 0) stop after that many lines or that long; without them it runs
	until Ctrl-C.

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
	A table of the devices: id, binary record index, rate, body frame and
	source.

*recalibrate* [*--device* _ID_]
	Calibration starts again at the next stillness; prints *recalibrating ID*
	per device.

*reload*
	gyrod reads its configuration again and applies it (as SIGHUP does); the
	reply says which devices were added, removed, restarted or left, and which
	settings wait for a restart.

*wait* [*--device* _ID_] [*--state* _STATE_] [*--timeout* _S_]
	Wait until every device (or _ID_) is in _STATE_: calibrated (the
	default, also reached by moving and tracking, which follow it), prior,
	waiting-still, calibrating, moving, tracking or no-data; any other name
	is a usage error. An unknown device, or a replay that ended, fails at once.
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
	or an unknown device is refused (exit 1), a file that is not JSON state
	exits 65, and nothing changes.

*state* *forget* [*--device* _ID_]
	Drop the stored calibration of the device (default: every device): the
	file is kept aside as _ID.state.forgotten_, and the device calibrates from
	scratch at its next stillness. For a swapped sensor.

# EXIT STATUS

One table for every command (*sysexits.h*(3head) where it has a code):

[[ *code*
:- *meaning*
|  0
:  done; for *wait*, the state is reached
|  1
:  the condition was not met: gyrod refused the request, an unknown device, *wait* timed out or cannot succeed, *record* lost records
|  2
:  gyrod cannot be reached, or it went away
|  64
:  usage: an unknown command or option, a value out of range
|  65
:  input that is not what it should be (*state import* of a file that is not a state)
|  66
:  an input file that cannot be read
|  73
:  an output file that cannot be written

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
