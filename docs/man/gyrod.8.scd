gyrod(8)

# NAME

gyrod - IMU gyro bias calibration daemon

# SYNOPSIS

*gyrod* [*--config* _FILE_] [*--source* _URI_]... [_OPTIONS_]

# DESCRIPTION

Low-cost MEMS gyros wake up with a new bias at every power-up. *gyrod* reads
gyros (Linux IIO devices, phone sensor streams, recordings or a simulated
device), detects when the platform is still, estimates the bias from the first
still second (a small CNN fused with the bias remembered from earlier boots of
the same device), refines it whenever the platform is still again, keeps it in
a state file per device, and serves bias-corrected angular rates with the bias
and its uncertainty to any number of clients on a Unix socket
(*gyrod-protocol*(7)).

Options come from the configuration file and its drop-ins (*gyrod.conf*(5))
and the command line, which wins; a *--source* on the command line replaces
the files' sources. With no source anywhere gyrod refuses to start and names
the file: it never serves simulated data unasked (*source = sim:* asks).

# SOURCES

One *--source* per device:

*sim:*[_key_=_value_,...]
	A simulated gyro following the seed paper's error model (seed=, rate=,
	scenario=, noise=, bi=, rrw=, ...).

*file:*_PATH_[,speed=_X_][,loop=1][,units=deg/s][,device=_ID_]
	A recording (phyphox, Xsens DOT or generic CSV), replayed; speed=0 is as
	fast as it is read.

*iio:*[_NAME_][@_CONTEXT_][,rate=_HZ_][,trigger=_T_][,mount=_M_][,accel=_NAME_][,buffer_ms=_MS_]
	A Linux IIO gyro through libiio. Without a name, the first device with
	angular-rate channels.

*serial:*_TTY_[,_BAUD_], *udp:*[_ADDR_]:_PORT_, *tcp:*_HOST_:_PORT_, *tcp-listen:*[_ADDR_]:_PORT_
	A phone's sensor-streaming app; format=hyperimu, sensorstream, phyphox,
	csv or auto.

Every source also takes *mount=*_M_ (a sensor-to-body rotation) and
*frame=*_NAME_, the body frame's name that RATE lines carry for clients
(a ROS frame_id such as imu_link; default the device id). A recording that
*gyroctl record* wrote replays through *file:* sample for sample.

# OPTIONS

*-h*, *--help*
	Print the options and exit.

*--version*
	Print the version and exit.

*--config* _FILE_
	The configuration file (default /etc/gyrod/gyrod.conf; a missing default
	file is no error). */dev/null* reads none.

*--print-config*
	Print the effective configuration, as a file that reads back the same, and
	exit.

*--source* _URI_
	A device; repeatable.

*--virtual* _NAME_=_DEV1_,_DEV2_,...[,weights=auto|equal]
	A virtual device over member devices of the same platform, served beside
	them; repeatable. Its rate is the weighted mean of the members'
	bias-corrected rates on a common time grid, its bias and sigma follow from
	theirs, and a member that disagrees with the others is excluded until it
	agrees again (_docs/arrays.md_). STATUS shows its members.

*--array-fault-sigmas* _N_
	A virtual device's member is excluded when it differs from the others
	by more than this many sigma (default 6).

*--socket* _PATH_
	The Unix socket to serve (default /run/gyrod/gyrod.sock). A file already
	there is replaced only when it is a socket no live gyrod answers on. Under
	systemd's socket activation the passed socket is used instead.

*--socket-group* _GROUP_
	The group that owns the socket (mode 0660).

*--state-dir* _DIR_
	Where the state files are kept, one per device (default /var/lib/gyrod).

*--calib-window* _S_
	Still seconds that make the first estimate (default 1).

*--target-sigma* _RAD/S_
	Refining stops once the bias sigma is below this (default 0.0001).

*--max-bias* _RAD/S_
	Bias estimates beyond this are rejected as absurd (default 0.2).

*--transient-sigmas* _SIGMAS_
	The power-on transient the calibrator models: the prior amplitude of a
	settling offset, in sigmas of a 1 s mean (default 2; 0: not modelled).

*--transient-tau* _S_
	That transient's settling time constant (default 0.5).

*--transient-settle* _S_
	Still data later than this after power-up are taken as settled whatever
	the shape of the settling (default 1.5). Once there are some, the bias
	served weighs the earlier data against them: data that stand off by more
	than the exponential explains count for less.

*--early-offset-probability* _P_
	How likely the early still data are to hold more than the exponential,
	before a device's own boots tell (default 0.05; 0: never weighed). Each
	boot stores how much more likely its data made it (a Bayes factor), and
	the next boots learn the device's own rate from them, this assumption
	counting as two boots.

*--offset-in-progress-probability* _P_
	Before the settle point, with a prior: how likely such an offset is still
	on, so that the bias served then carries it, before a device's own boots
	tell (default 0.01; 0: never weighed). The latest still data are weighed
	against the prior. The same boots' Bayes factors teach it, this
	assumption counting as two boots: a device whose boots hold offsets is
	served them while they last, one whose boots do not loses nothing.

*--settling-shape-sigmas* _Z_
	Each boot stores its settling profile: per quarter second after power-up
	up to the settle point, how its still data stood from its settled mean.
	Where, summed over some run of neighbouring bins, the earlier boots'
	profiles stand beyond what the exponential explains by this many sigmas
	(their chi-square as a normal deviate), the transient takes the shape
	they show instead (default 2.5; 1000: never). STATUS says which
	(*settling.shape*), and how far they stood (*settling.shape_sigmas*).

*--settling-shape-possible-sigmas* _Z_
	Below *--settling-shape-sigmas*, a shape the profiles may show is not
	taken, but not ruled out: from this deviate up to that one, the sigma
	takes the shape's offset on the share of boots given by the way between
	the two (their mixture's 1 % beyond 2.58 sigmas), while
	the bias served keeps the exponential (default 1.5; 1000: never). A short
	early bump whose quarter-second bins are too noisy to tell it on most
	devices is then covered in part (*settling.shape_possible*).

*--noise-density* _N_
	The gyro's white noise density, rad/s/sqrt(Hz); 0 takes it from the source,
	the device's history, or learns it (default 0).

*--bias-instability* _B_
	The gyro's bias instability, rad/s (default 0: unknown). Unknown, gyrod
	learns it from the device's own still data, over its boots (the state
	file keeps the sums), and assumes 3e-5 until it is known to within 50 %.

*--rrw* _K_
	The gyro's rate random walk, rad/s/sqrt(s) (default 0: unknown). Unknown,
	gyrod learns it from the same still data as B, once its square is known to
	within 50 %, and takes 0 until then; an axis whose own data tell its K
	apart from the others' takes its own.

*--repeatability* _RAD/S_
	The turn-on bias spread assumed for a device's second boot, where one
	earlier boot says nothing of it; every boot after updates it (default
	0.005).

*--spread-flat-below-noise*
	Below the noise of the boots' own estimates, the scatter of a few boots
	cannot tell a spread from none. By default the learned spread's prior
	lets two boots that agree narrow the next boot's sigma at once. From
	six boots on, that prior is then overconfident on a device whose spread
	is about that noise: 0.95 within 3 sigma. With this flag the prior is
	flat in the spread there. The sigma served then holds 99 % within 3
	sigma at 1, 3 and 10 s after power-up, and the first second's sigma is a
	little wider (about 0.85 within 1 sigma at 0.5 s, against 0.81).

*--history-boots* _N_
	Boots remembered per device for the prior (default 32).

*--state-write-interval* _S_
	Least time between steady-state writes of a state file (default 60).

*--state-retry-interval* _S_
	A failed state write is tried again this often (default 5).

*--no-data-timeout* _S_
	A device without samples this long is in state no-data (default 1).

*--max-clients* _N_
	Clients served at once (default 64); beyond, an idle one gives its place,
	else the new one is refused.

*--client-queue* _S_
	Each watching client's queue, in seconds of data (default 1).

*--client-stall-timeout* _S_
	A client whose queue stays full this long is disconnected (default 5).

*--client-idle-drop* _S_
	When every place is taken, a client that has neither watched nor asked
	anything this long gives its place to a new one (default 60).

*--clock-step* _S_
	When the offset of CLOCK_REALTIME or CLOCK_BOOTTIME from CLOCK_MONOTONIC
	moves this much (a wall-clock step, NTP slewing, a resume), watching
	clients get a CLOCK line with the new offsets (default 0.001).

*--weights* _FILE_
	The CNN weight file (default: the installed one).

*--no-cnn*
	Classical estimator only.

*--rt-priority* _N_
	SCHED_FIFO priority 1..99 with locked memory; 0 is normal scheduling.

*--gpio-led* _LINE_, *--gpio-button* _LINE_, *--gpio-stationary* _LINE_
	GPIO lines: CHIP:OFFSET (gpiochip0:17) or a line name, *!* for active-low.
	The LED is on while calibrating, off once calibrated and blinks on a fault
	(a device without data, a state that cannot be saved); the button
	recalibrates; the stationary input declares the platform still while
	asserted and forbids calibration while released.

*--gpio-debounce* _S_
	Button debounce (default 0.05).

*--gpio-required*
	A configured GPIO line that is missing fails the start instead of a
	warning.

*-v*, *--verbose*
	Debug lines from every module.

*--debug* _CATEGORIES_
	Debug lines from these modules only: daemon, server, state, gpio, iio,
	phone, file, or all. Any other name is an error that lists these.

# SIGNALS

*SIGTERM*, *SIGINT*
	Save every device's state and exit.

*SIGHUP*
	Read the configuration again (as *gyroctl reload* does). Sources and
	virtual devices added start, removed ones stop, changed ones restart;
	unchanged devices keep their calibration, their clients and their
	sequence numbers. The file is read off the event loop, so clients are
	served meanwhile. An invalid
	file is refused with file:line in the log, and the running configuration
	stays. Settings that cannot change in a running gyrod (the socket, the
	state directory, GPIO, client limits, the CNN) are reported as taking effect
	at the next start.

# SERVICE

As a systemd service (*gyrod.service*, *gyrod.socket*), gyrod runs as user
gyrod, sends READY=1 once its configuration is valid and its socket bound
(whether its devices are there or not), and feeds the watchdog while its event
loop turns. A device that is missing, unplugged or not yet connected is a
device state (no-data, with the reason, in STATUS and DEVICE lines, STATUS=
and the LED), never a restart; it is tried again, 1 s growing to 30 s, and
calibrates once it appears. A device that appears is picked up at once,
whatever the backoff reached: serial and *file:* paths and the local IIO bus
are looked at every 0.25 to 0.5 s. *gyrod-calibrated.target* is reached once
every device is calibrated (*gyrod-wait-calibrated.service*, *gyroctl wait*).

The udev rule gives group gyrod an ACL on IIO gyros and on any device a
local rule marks *ENV{GYROD}="1"*, and changes no node's owner, group or
mode: a tty or gpiochip gyrod was not given stays its group's.

# LOGGING

When stderr is the journal (*JOURNAL_STREAM* names fd 2's device and inode,
as *sd_journal_stream_fd*(3) documents), gyrod logs natively with these
fields: *MESSAGE=*, *PRIORITY=* (3 error to 7 debug), *SYSLOG_IDENTIFIER=gyrod*,
*GYROD_CATEGORY=* (daemon, server, state, gpio, iio, phone, file) and, on a
device's lines, *GYROD_DEVICE=* (its id): *journalctl GYROD_DEVICE=ID* shows
one device. Without journald's socket it writes *<N>*-prefixed lines to the
stream instead. Anywhere else (a terminal, a file, a pipe, even one that
inherited *JOURNAL_STREAM*) lines read *gyrod: LEVEL: subject: message*.

Client connections are logged at debug, with a count at info once a minute;
repeated moving/tracking changes at debug, with one info line per device per
10 s.

# EXIT STATUS

0 on a clean shutdown; 1 when the configuration or the socket is unusable at
startup; 70 on an internal error.

# FILES

_/etc/gyrod/gyrod.conf_
	The configuration (*gyrod.conf*(5)).

_/etc/gyrod/gyrod.conf.d/\*.conf_
	Drop-ins, read in name order after it.

_/var/lib/gyrod/ID.state_
	A device's state: bias, sigma, noise density, the history of its boots.

_/run/gyrod/gyrod.sock_
	The client socket.

# SEE ALSO

*gyroctl*(1), *gyrod.conf*(5), *gyrod-protocol*(7)
