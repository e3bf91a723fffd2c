# Tests for src/app (added by the issue that builds it).
