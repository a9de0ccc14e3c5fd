gyrod-exporter(1)

# NAME

gyrod-exporter - gyrod's status as Prometheus metrics

# SYNOPSIS

*gyrod-exporter* [*--socket* _PATH_] [*--listen* _ADDR_:_PORT_] [*--timeout* _S_]

# DESCRIPTION

*gyrod-exporter* serves */metrics* over HTTP in the Prometheus text format.
At each scrape it asks *gyrod*(8) for STATUS over its socket
(*gyrod-protocol*(7)) and turns the answer into metrics, as chrony_exporter
does for chronyd; gyrod itself serves no HTTP. Started by
*gyrod-exporter.socket* (127.0.0.1:9477), it serves on the socket systemd
passes and ignores *--listen*.

# OPTIONS

*--socket* _PATH_
	gyrod's socket (default /run/gyrod/gyrod.sock).

*--listen* _ADDR_:_PORT_
	Where to serve without socket activation (default 127.0.0.1:9477; *[::]:9477*
	for every address).

*--timeout* _S_
	How long a scrape waits for gyrod (default 2).

# METRICS

Per daemon: *gyrod_up* (1 when gyrod answered this scrape; when it is 0 no
other gyrod metric is there), *gyrod_info{release}*, *gyrod_uptime_seconds*,
*gyrod_clients*, *gyrod_state_unsaved_devices*, and the counters
*gyrod_drops_total*, *gyrod_state_writes_total*,
*gyrod_state_write_errors_total*, *gyrod_reloads_total*,
*gyrod_reloads_refused_total*.

Per device (label *device*): *gyrod_bias_rad_s* and *gyrod_bias_sigma_rad_s*
(label *axis*: x, y, z), *gyrod_device_state* (1 for the label *state* the
device is in), *gyrod_rate_measured_hz*, *gyrod_noise_density_rad_s_sqrt_hz*,
*gyrod_last_calibration_age_seconds* (absent before any calibration),
*gyrod_temperature_celsius* (devices with a sensor), *gyrod_source_connected*,
*gyrod_early_offset_probability*, *gyrod_offset_in_progress_probability*,
*gyrod_settling_shape_learned*, *gyrod_settling_shape_sigmas* and
*gyrod_settling_shape_possible* (what the device's boots taught of its
settling: STATUS's *settling*, in docs/protocol.md; the sigmas absent until
weighed), and the counters *gyrod_samples_total*, *gyrod_gaps_total*,
*gyrod_nonfinite_samples_total*, *gyrod_absurd_samples_total*,
*gyrod_read_errors_total*, *gyrod_time_errors_total*,
*gyrod_reconnects_total*, *gyrod_overruns_total*, *gyrod_stalls_total*.

The gyro metrics carry the unit suffix of the protocol's fields (*\_rad\_s*)
so that a dashboard and a RATE line name the same thing; *promtool check
metrics* flags that as abbreviated units and nothing else.

# EXAMPLE

```
scrape_configs:
  - job_name: gyrod
    static_configs:
      - targets: ['board1:9477', 'board2:9477']
```

An alert on a sensor that lost its calibration:
*max by (device) (gyrod_bias_sigma_rad_s) > 0.005*.

# SEE ALSO

*gyrod*(8), *gyroctl*(1), *gyrod-protocol*(7)
