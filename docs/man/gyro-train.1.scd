gyro-train(1)

# NAME

gyro-train - train the gyrod bias CNN

# SYNOPSIS

*gyro-train* [*-o* _FILE_] [*--real* _CSV_...] [*--sim-windows* _N_] [*--seed* _N_]

*gyro-train* *--loo* *--real* _CSV_...

# DESCRIPTION

*gyro-train* trains the small convolutional network gyrod runs on the first
still seconds after power-up, on simulated boots of the paper's error model
and, with *--real*, on real still recordings labelled by their whole-record
mean. It uses Adam with early stopping on a held-out split, and writes the
weights as the JSON file gyrod, *gyro-eval*(1) and *gyro-cnn-bench*(1) read.
The run is reproducible: one *--seed* fixes the data, the split and the
initialisation. Threads change the speed, not the result.

# OPTIONS

*-o*, *--out* _FILE_
	The weight file to write (default model/weights/gyrod-cnn.json).

*--real* _CSV_...
	Real still recordings (CSV), labelled by their whole-record mean.

*--sim-windows* _N_
	Simulated training windows (default 8000).

*--real-copies* _N_
	Augmented copies of each real window (default 20).

*--transient-share* _F_
	The share of simulated boots with a power-on transient, 0 to 1 (default 0.5).

*--epochs* _N_
	Most epochs (default 40).

*--patience* _N_
	Early-stopping patience in epochs (default 6).

*--batch* _N_
	Minibatch size (default 64).

*--lr* _F_
	Adam step size (default 0.003).

*--threads* _N_
	Gradient threads (default 2).

*--seed* _N_
	Seed of the data, the split and the initialisation (default 1).

*--loo*
	Leave-one-recording-out evaluation on *--real* instead of writing weights.

*-q*, *--quiet*
	No per-epoch lines.

*--version*, *-h*, *--help*
	The version, or this summary.

# EXIT STATUS

0 done. Anything else is a failure, its reason on standard error: a
recording, weight file or output that cannot be used, or a usage error
(the code CLI11 gives it).

# SEE ALSO

*gyro-eval*(1), *gyro-cnn-bench*(1), *gyrod*(8)
