gyro-phone-sim(1)

# NAME

gyro-phone-sim - a phone that streams its gyro, as sensor apps do

# SYNOPSIS

*gyro-phone-sim* [*--format* _F_] *--to* _TARGET_ [*--sim* _URI_|*--file* _CSV_] [_FAULTS_]

# DESCRIPTION

*gyro-phone-sim* plays *sim:* data, or a recording, in the line formats of
the phone apps gyrod's phone sources read (HyperIMU, SensorStream, phyphox,
CSV), over a pty, UDP or TCP, at the samples' own times. It can add what
real links do: clock skew, send jitter, garbage, duplicated and reordered
lines, and an unplug. With *--truth* it writes what it sent, so a test can
hold gyrod's served rates against it.

# OPTIONS

*--to* _TARGET_
	*pty:*_LINK_ (a pty whose slave is symlinked at LINK; gyrod reads
	*serial:*_LINK_), *udp:*_HOST_:_PORT_, *tcp:*_HOST_:_PORT_, or
	*tcp-listen::*_PORT_.

*--format* _F_
	hyperimu (default), sensorstream, phyphox or csv.

*--sim* _URI_
	The *sim:* URI to play (its rate is the phone's).

*--file* _CSV_
	A recording to play instead, as *file:* reads it.

*--seconds* _S_
	How long to stream (default 30).

*--skew-ppm* _PPM_
	Phone clock rate error.

*--jitter-ms* _MS_
	Send delay, half-normal sigma.

*--garbage-pct* _P_
	Bad lines inserted, percent of valid ones.

*--dup-pct* _P_
	Lines sent twice, percent.

*--reorder-pct* _P_
	Lines held back and sent after the next one, percent.

*--unplug-at* _S_
	Drop the link at this time (default -1: never). A pty's link is removed,
	as udev removes an unplugged tty's.

*--unplug-for* _S_
	And bring it back after this long (default 1).

*--truth* _FILE_
	Write t\_ns,gx,gy,gz,bx,by,bz for each valid sample sent.

*--seed* _N_
	Seed of the garbage and the jitter (default 1).

*--version*, *-h*, *--help*
	The version, or this summary.

# EXIT STATUS

0 streamed; non-zero with the reason on standard error when the link or the
recording cannot be used.

# EXAMPLES

	gyro-phone-sim --to pty:/tmp/phone --format hyperimu &++
gyrod --source serial:/tmp/phone,format=auto

# SEE ALSO

*gyrod*(8), *gyrod.conf*(5) (the *serial:*, *udp:* and *tcp:* sources), docs/phone.md
