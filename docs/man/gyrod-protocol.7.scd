gyrod-protocol(7)

# NAME

gyrod-protocol - the protocol gyrod serves on its Unix socket, version 1

# DESCRIPTION

Newline-delimited JSON over a Unix stream socket (default
_/run/gyrod/gyrod.sock_, mode 0660, group gyrod). Every line gyrod sends is a
JSON object with a *class*. Usable by hand:

```
socat - UNIX-CONNECT:/run/gyrod/gyrod.sock
```

On connect gyrod sends *{"class":"VERSION","release":"0.2.0","proto":1}*.
*proto* changes only with incompatible changes; new fields and classes may be
added within a version, so a client ignores what it does not know.
Under socket activation the first connection starts gyrod, and VERSION comes
once it has started, seconds later on a slow board: the SDKs wait 15 s for it.

# REQUESTS

One JSON object per line, with a string *cmd*. A key given twice, an unknown
key, or a value out of range is an ERROR; the connection stays.

*{"cmd":"watch"}*
	*WATCH*, then one *RATE* line per sample of every device. Options:
	*"device":"ID"* (one device), *"rate":HZ* (0, every sample, or 0.01 to
	100000: the corrected rate, raw rate and bias averaged over each period),
	*"raw":true* (the uncorrected rate too), *"format":"binary"* (fixed
	records, below; *"version":2* for the 160-byte ones), *"samples":true*
	(SAMPLE lines instead of RATE: what the source delivered, for *gyroctl
	record*). The WATCH reply carries *clock*: *realtime_offset_ns* and
	*boottime_offset_ns*, which put a *t_ns* on CLOCK_REALTIME and
	CLOCK_BOOTTIME by addition.

*{"cmd":"unwatch"}*
	*{"class":"WATCH","enable":false}*; records stop.

*{"cmd":"status"}* [*"device"*]
	*STATUS*: uptime, clients, drops, state writes, and per device its source,
	rates, state, method, bias and sigma, still time, counters and the
	source's health (*connected*, *reconnects*, *stalls*, *overruns*,
	*time_errors*, *last_error*, and the source's own figures). A virtual
	device's entry adds *members*: each one's *health* (healthy, disagrees,
	no-data), *weight*, *noise_rad_s*, *disagreement_sigmas*, *exclusions* and
	*excluded_at_s*. The state is a calibration state, no-data, or ended (a
	*file:* replay that finished). Before a device's first sample *bias*,
	*bias_sigma* and *noise_density_rad_s_sqrt_hz* are null: no estimate, not
	a sigma of 0.

*{"cmd":"devices"}*
	*DEVICES*: each device's id, source URI, rate and index.

*{"cmd":"recalibrate"}* [*"device"*]
	*RECALIBRATE* with the devices whose calibration restarts.

*{"cmd":"reload"}*
	gyrod reads its configuration again: *RELOAD* with the devices *added*,
	*removed*, *restarted* and *unchanged*, and the settings that
	*needs_restart*; or an ERROR naming file:line, and nothing changes.

*{"cmd":"version"}*
	*VERSION* again.

*{"cmd":"state"}* [*"device"*]
	*STATE*: per device its *file* in the state directory and the stored
	*state* (null when none is), as *gyroctl state export* prints it: bias,
	sigma, method, noise density, the boots remembered (*history*) and a
	*crc32*. A calibration not yet written is written first.

*{"cmd":"forget"}* [*"device"*]
	*FORGET*: the devices whose state file was moved aside (*moved_to*, as
	_ID.state.forgotten_); each calibrates from scratch, this boot's learning
	gone too, as after a sensor swap.

*{"cmd":"import"}* with *"state":{...}* [*"device"*]
	*IMPORT*: the state is written, then served at once as the device's prior
	(state *prior*), and kept across restarts. The state is an export, or for
	factory provisioning only *bias_rad_s* and *sigma_rad_s* (rad/s); a *crc32*,
	when present, must match; *"device"* puts it onto another device. A bias
	beyond *max-bias* or a sigma outside (0, 1] rad/s is an ERROR, and nothing
	changes.

# REPLIES AND EVENTS

*RATE*
	*device*, *seq* (per device; a jump means lost samples), *t_ns*
	(CLOCK_MONOTONIC), *gyro* (corrected rate, body frame, rad/s), *bias*,
	*bias_sigma* (rad/s), *state* (prior, waiting-still, calibrating,
	calibrated, moving, tracking), *gyro_sigma* (the corrected rate's 1-sigma
	as a measurement: bias sigma and one sample's white noise in quadrature,
	rad/s), *frame* (the source's frame=, else the device id), *accel* (m/s^2,
	the same body frame) and *temp_c* (degC) when the device measures them
	(absent otherwise, never zero), *raw* with raw=true, and *drops* once this
	client has lost records by reading too slowly.

*CLOCK*
	*clock* as in the WATCH reply, sent to every watching client when an
	offset moved by *clock-step* (1 ms) or more: the wall clock was set, NTP
	slewed it that far, or the system resumed. Later records take the new
	offsets.

*SAMPLE*
	With *"samples":true*: *device*, *seq*, *t_ns*, *gyro*, and *accel* and
	*temp_c* when present, as the source delivered them (body frame), every
	digit kept, non-finite values as null.

*DEVICE*
	*device*, *state*, *message*: a device's data stopped (state no-data, with
	the reason), flows (again), a replay ended (state ended), or the device
	was removed or restarted by a reload. RATE lines pause in between; the connection stays.

*ERROR*
	*message*: what was wrong with a request.

# BINARY RECORDS

With *"format":"binary"*, each sample is a 96-byte little-endian record after
the WATCH line: u32 magic 0x31525947 ("GYR1"), u16 size 96, u16 flags 0, u32
device index (as in DEVICES), u32 state code (0 prior, 1 waiting-still, 2
calibrating, 3 calibrated, 4 moving, 5 tracking), u64 seq, i64 t_ns, f64[3]
gyro, f64[3] bias, f32[3] bias sigma, u32 drops (saturating).

With *"version":2*, 160 bytes: magic 0x32525947 ("GYR2"), size 160, flags
(bit 0 accel present, bit 1 temp_c present), the version 1 fields at the
same offsets, then at 96 f32[3] gyro_sigma, at 108 f32 temp_c, at 112 f64[3]
accel, at 136 f64[3] raw gyro. An absent field is NaN with its flag clear.

Replies, DEVICE and CLOCK lines still come as JSON lines: a line starts with
*{*, a record with its magic and size. _<gyrod/binary_record.h>_ decodes
either version.

# CLIENT LIMITS

*Queue*: a watching client is sent records as fast as it reads; what it has
not read waits in a queue of about *client-queue* seconds (default 1) of the
fastest device's samples, at least 16 and at most 8192 records. When the queue
is full the oldest record is dropped and counted (*drops*); a client full for
*client-stall-timeout* seconds (default 5) is disconnected. Memory grows with
what a client has queued, not at connect.

*Clients*: at most *max-clients* (default 64). When all places are taken, a
client that has neither watched nor asked anything for *client-idle-drop*
seconds (default 60) gives its place to the new one (and gyrod logs it); else the new client gets an ERROR and is
closed. gyrod accepts at most 8 connections per wake-up, so a client
connecting in a loop cannot starve the others.

*Requests*: at most 65536 bytes a line (an import with 32 boots of history fits); a longer line gets an ERROR and is
discarded up to its newline. Replies not read are kept up to 1 MiB.

*Half-close*: a client that closes its sending side still gets the replies to
what it asked, then the connection closes (a watching client is served until
it closes the connection).

# SEE ALSO

*gyrod*(8), *gyroctl*(1)
