"""The bus contract: every message of axiscal as a versioned msgspec Struct, and the keys.

Pure data: nothing here talks to Zenoh or to hardware, so any client can import it.
"""

from __future__ import annotations

from .lazy import lazy_exports

#: exported name -> the module that defines it, imported on first use (PEP 562): a client
#: that needs one table or label (``axiscal analyze``: ``tables``, ``metrics``) does not
#: load every message of the contract and msgspec (issue 16: start-up of the analyze command)
_EXPORTS: dict[str, str] = {
    **dict.fromkeys(("DecodeError", "convert", "decode", "encode", "encode_json", "to_builtins"), ".codec"),
    **dict.fromkeys(("ErrorMapCheckResult", "Verdict"), ".commissioning"),
    **dict.fromkeys((
        "SCHEMA_VERSION", "AxisName", "CellName", "DeviceIdentity", "Direction", "ErrorReply", "FieldError", "JobId",
        "RunId", "clip",
    ), ".common"),
    "DriftTestJob": ".drift",
    **dict.fromkeys((
        "Accepted", "ApplyCompensationJob", "CheckErrorMapJob", "ClearReply", "CompensationTable", "ControlReply",
        "HomeJob", "IsoTestJob", "Job", "JobInfo", "JobList", "JobRequest", "JobState", "MoveJob", "MoveRequest",
        "Rejected", "SubmitReply", "ZeroJob",
    ), ".jobs"),
    "CalibrateJob": ".calibrate",
    "ErrorMapState": ".errormap_state",
    "Keys": ".keys",
    "DaemonClaim": ".presence",
    **dict.fromkeys((
        "Capture", "DwellCapture", "InterferometerSetup", "MaterialCompensation", "Motion", "ReportMeta",
        "StabilityCapture", "TargetList", "TargetRange", "Targets", "TestProgram",
    ), ".program"),
    **dict.fromkeys((
        "DaemonStatus", "Provenance", "ProvenanceError", "SecurityEvent", "TrustStore", "Verified",
    ), ".provenance"),
    **dict.fromkeys(("METRIC_KEYS", "Artefact", "Conformance", "ResultSummary"), ".results"),
    **dict.fromkeys((
        "CapturedPoint", "CaptureSamples", "ChannelStats", "Paused", "PlannedMove", "PointCaptured", "PointReplay",
        "Progress", "Resumed", "RunEvent", "RunInfo", "RunList", "RunStart", "RunState", "RunStatus", "RunStop",
        "SampleReplay",
    ), ".runs"),
    **dict.fromkeys(("AxisState", "EnvReading", "LogRecord", "SampleBatch"), ".telemetry"),
    **dict.fromkeys(("validate_job", "validate_program", "validate_request"), ".validation"),
}


__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS, globals())
