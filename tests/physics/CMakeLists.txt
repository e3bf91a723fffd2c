# Tests for src/physics (added by the issue that builds it).
