# Tests for src/hw (added by the issue that builds it).
