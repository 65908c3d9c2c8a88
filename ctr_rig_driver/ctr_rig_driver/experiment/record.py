"""What ``experiment.json`` holds about a run."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
import json
from pathlib import Path

__all__ = ['RunRecord']


@dataclass
class RunRecord:
    """What experiment.json holds."""

    command: list[str]
    protocol: dict
    options: dict
    plant_overrides: dict = field(default_factory=dict)
    started_at: str = ''
    startup_s: float | None = None
    protocol_s: float | None = None
    teardown_s: float | None = None
    steps_done: int = 0
    unsettled_steps: list[int] = field(default_factory=list)
    mean_step_ms: float | None = None
    interrupted: bool = False
    faults: list[dict] = field(default_factory=list)
    resets: list[dict] = field(default_factory=list)
    processes: dict = field(default_factory=dict)
    recording: dict | None = None
    """The bag's ``{topic: {received, lost}}`` (bag.read.recording), as summary.json's."""
    load: dict | None = None
    """A loaded run's load (experiment.load.TipLoad.as_record) and each time its wrench was
    sent (``sent``: why, stamp_ns, taken_by); None: no load."""

    def write(self, folder: Path) -> Path:
        """Write ``folder/experiment.json``; returns its path."""
        path = folder / 'experiment.json'
        path.write_text(json.dumps(asdict(self), indent=2, default=str) + '\n')
        return path


# --------------------------------------------------------------------------- the run
