"""Nova timeouts for wall-clock tests on a loaded 2-core test machine, where a process can be starved for tenths of
a second (CI, 21 Dec 2026: the whole suite at half speed). The defaults (feedback 0.1 s, replies 0.5 s, 64
outstanding) are for a controller box on its own."""

NOVA_TOML = ("[nova]\nfeedback_timeout_s = 0.5\nreply_timeout_s = 2.0\nmax_outstanding_replies = 500\n"
             "enable_timeout_s = 3.0\n")
