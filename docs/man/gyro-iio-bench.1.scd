gyro-iio-bench(1)

# NAME

gyro-iio-bench - the cost of decoding IIO scans, against memcpy

# SYNOPSIS

*gyro-iio-bench* [*--scans* _N_] [*--reps* _N_]

# DESCRIPTION

*gyro-iio-bench* decodes buffers of IIO scans into samples, for several
scan layouts, and prints the scans decoded per second beside a memcpy of
the same buffer in the same run, so the ratio says what decoding costs on
this machine. It prints numbers and asserts nothing.

# OPTIONS

*--scans* _N_
	Scans per pass (default 200000).

*--reps* _N_
	Passes; the best is reported (default 7).

*--version*, *-h*, *--help*
	The version, or this summary.

# EXIT STATUS

0 measured.

# SEE ALSO

*gyro-bench*(1), *gyrod*(8), docs/iio.md
