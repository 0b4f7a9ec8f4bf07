"""The HTML flight report (`xrlflight report`): every decision of a flight, explained."""

from .report import (
    LEGEND,
    MAX_REPORT_BYTES,
    PRESET_SEGMENTS_S,
    ReportResult,
    build_report_data,
    marked_instants,
    preset_segments,
    render_html,
    write_report,
)

__all__ = [
    "LEGEND",
    "MAX_REPORT_BYTES",
    "PRESET_SEGMENTS_S",
    "ReportResult",
    "build_report_data",
    "marked_instants",
    "preset_segments",
    "render_html",
    "write_report",
]
