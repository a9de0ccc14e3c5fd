gyro-sim(1)

# NAME

gyro-sim - write a simulated gyro recording with its true bias

# SYNOPSIS

*gyro-sim* [*--scenario* _NAME_|_SCRIPT_] [*--seconds* _S_] [*--seed* _N_] [*--boot* _N_] [*-o* _FILE_]

# DESCRIPTION

*gyro-sim* writes what gyrod's *sim:* source would read, as a CSV that the
*file:* source and *gyro-eval*(1) replay: the gyro error model of the method
paper (white noise, bias instability, rate random walk, a turn-on bias drawn
per device and boot, an optional power-on transient), with the motion of a
scenario. One device is one *--seed*; each power cycle is one *--boot*, so
a series of boots of one device shares its turn-on bias distribution.

The columns are those of docs/recording.md: *t\_ns* and the gyro (rad/s),
then the accel (m/s²) and the temperature (°C) when the model has them.

# OPTIONS

*--scenario* _NAME_|_SCRIPT_
	A preset (*boot-still*, the default) or a script of still and rotating
	spans, as docs/sim.md gives them.

*--seconds* _S_
	Length of the recording (default 60).

*--seed* _N_
	The device (default 1).

*--boot* _N_
	The power-cycle index of that device (default 0).

*--device* _NAME_
	The device's name (default sim0).

*--rate* _HZ_
	Sample rate (default 200).

*--sim* _OPTIONS_
	More *sim:* options, e.g. *noise=2e-3,bi=1e-4* (gyrod.conf(5), SOURCES).

*-o*, *--out* _FILE_
	The CSV to write; *-* (the default) is standard output.

*--print-truth*
	Print the turn-on bias of this device and boot as one JSON object, and exit.

*--version*, *-h*, *--help*
	The version, or this summary.

# EXIT STATUS

0 done. Anything else is a failure, its reason on standard error: a
recording, weight file or output that cannot be used, or a usage error
(the code CLI11 gives it).

# EXAMPLES

	gyro-sim --seed 7 --boot 2 --seconds 30 -o boot2.csv++
gyrod --source file:boot2.csv,speed=0

# SEE ALSO

*gyro-eval*(1), *gyro-phone-sim*(1), *gyrod.conf*(5)
