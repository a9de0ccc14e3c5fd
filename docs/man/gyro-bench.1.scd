gyro-bench(1)

# NAME

gyro-bench - gyrod's latency, throughput, CPU and memory, against a relay

# SYNOPSIS

*gyro-bench* [*--gyrod* _PATH_] [*--seconds* _S_] [*--latency-rounds* _N_] [*--json*]

# DESCRIPTION

*gyro-bench* runs the gyrod binary on simulated devices at several rates
and client counts and measures the sample-to-client latency, the records
served per second, the CPU time and the resident memory. Each figure is
printed beside the same one for a plain relay measured in the same run (a
program that reads the same source and writes the same records with no
estimation), so the ratios hold on a loaded or slow machine; the absolute
figures are for the machine at hand only.

# OPTIONS

*--gyrod* _PATH_
	The gyrod binary (default: the one built beside it).

*--seconds* _S_
	Measuring time per case (default 5).

*--latency-rounds* _N_
	Alternating gyrod and relay latency rounds, 1 to 100 (default 10).

*--json*
	One JSON object.

*--version*, *-h*, *--help*
	The version, or this summary.

# EXIT STATUS

0 measured; non-zero with the reason on standard error when gyrod could
not be run.

# SEE ALSO

*gyro-cnn-bench*(1), *gyro-iio-bench*(1), *gyrod*(8)
