"""The behaviour library: plans precomputed over robot-to-prop poses (`build`), stored in SQLite (`store`),
looked up, re-anchored and checked online (`lookup`). Settings: config/library.yaml (`settings`)."""
