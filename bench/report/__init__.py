"""`bench report RUN_DIR [RUN_DIR ...]`: report.md and a self-contained report.html, read
from run folders only (trials.jsonl, summary.json, config.json, observations/), so any
finished or partial run can be reported without the simulator.

load.py reads a folder, content.py builds the report's content (one dict, documented there),
figures.py draws (charts, grasps on observations), render.py only formats the content.
"""

from bench.report.content import report_content
from bench.report.load import RunFolder, load_run
from bench.report.render import write_report

__all__ = ["RunFolder", "load_run", "report_content", "write_report"]
