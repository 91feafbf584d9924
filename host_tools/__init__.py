"""Host-side tools: SIL harness, PIL harness, serial logger, reports."""
