gyro-cnn-bench(1)

# NAME

gyro-cnn-bench - the CNN's inference time, against the window mean

# SYNOPSIS

*gyro-cnn-bench* [*--weights* _FILE_] [*--seconds* _S_] [*--rate* _HZ_] [*--reps* _N_]

# DESCRIPTION

*gyro-cnn-bench* times one run of gyrod's bias CNN on a window of still
data, the work gyrod does once after power-up, and prints it beside the
time of the plain window mean in the same run. It reads the installed
weights, so it also checks that gyrod-data is in place.

# OPTIONS

*--weights* _FILE_
	The CNN weight file (default: the installed one).

*--seconds* _S_
	Window length (default 10).

*--rate* _HZ_
	Sample rate (default 200).

*--reps* _N_
	Timed batches; the median is reported (default 9).

*--version*, *-h*, *--help*
	The version, or this summary.

# EXIT STATUS

0 measured; non-zero with the reason on standard error when the weights
cannot be read.

# SEE ALSO

*gyro-train*(1), *gyro-eval*(1), *gyrod*(8)
