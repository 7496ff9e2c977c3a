"""vsaexec options that widen its watchdogs against host stalls, for the tests
that check something else (tests/runtime Run, tests/canopen): this machine is a
shared VM whose processes stall now and then for tens of ms even under
SCHED_FIFO (steal time, measured up to 120 ms in the bench). The executor's
feedback watchdog and its overrun bound to 400 ms (a stall slips the phase
instead of quick-stopping), its following window and the drives' own to 1 rad (a
stalled simulator lags its targets), the drives' RPDO deadline and the heartbeat
consumer times to 400 ms (--drive-timeout-ms). A test about one of them passes
its own value after these (the last wins; a watchdog test in command periods
takes BESIDE_WATCHDOG)."""

# all but the feedback watchdog (--watchdog-ms, when given, wins over --watchdog-periods)
BESIDE_WATCHDOG = ("--overrun-periods", "200", "--following-window", "1.0", "--drive-timeout-ms", "400",
                   "--drive-follow-window", "1.0")
STALL_MARGINS = ("--watchdog-ms", "400") + BESIDE_WATCHDOG
