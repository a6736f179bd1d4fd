"""What is in a bag: topics, types, counts, rates, duration, size (``mrr bag-info``).

Works on a bag directory (metadata.yaml + .mcap files) or on a single .mcap file, from the files
themselves (their summaries and message times), so it also works on bags from ``ros2 bag``.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader

from mrr_bringup.exceptions import MrrError
from mrr_bringup.hints import mrr_command
from mrr_bringup.recorder import BagError, bag_files, is_finalised
from mrr_bringup.recording_loss import TopicLoss, loss_from_custom_data
from mrr_bringup.rosbag2_schema import BagMetadata


@dataclass
class TopicSummary:
    """One topic of a bag. Times in ns since the epoch (or sim time)."""

    name: str
    type: str
    count: int = 0
    first_ns: int = 0
    last_ns: int = 0

    @property
    def rate_hz(self) -> float:
        """Mean message rate over the topic's own span, Hz (0 with fewer than two messages)."""
        span = self.last_ns - self.first_ns
        return (self.count - 1) / (span * 1e-9) if self.count > 1 and span > 0 else 0.0


@dataclass
class BagSummary:
    """A bag as ``bag-info`` reports it."""

    path: Path
    files: list[Path]
    size_bytes: int
    profile: str
    library: str
    ros_distro: str
    topics: list[TopicSummary] = field(default_factory=list)
    #: The recorder's loss count per topic (None: the bag carries none, e.g. from ros2 bag).
    loss: dict[str, TopicLoss] | None = None

    @property
    def lost(self) -> int | None:
        """Messages the recorder counted as lost, all topics (None: not counted)."""
        return None if self.loss is None else sum(t.lost for t in self.loss.values())

    @property
    def message_count(self) -> int:
        """All messages of all files."""
        return sum(t.count for t in self.topics)

    @property
    def start_ns(self) -> int:
        """Time of the first message, ns."""
        return min((t.first_ns for t in self.topics if t.count), default=0)

    @property
    def end_ns(self) -> int:
        """Time of the last message, ns."""
        return max((t.last_ns for t in self.topics if t.count), default=0)

    @property
    def duration_s(self) -> float:
        """Last minus first message time, s."""
        return (self.end_ns - self.start_ns) * 1e-9

    def to_json(self) -> str:
        """The summary as JSON (paths as strings, rates included)."""
        data = asdict(self)
        data["path"] = str(self.path)
        data["files"] = [str(p) for p in self.files]
        for t, d in zip(self.topics, data["topics"], strict=True):
            d["rate_hz"] = t.rate_hz
        data["loss"] = None if self.loss is None else {k: v.to_dict() for k, v in self.loss.items()}
        data.update(
            lost=self.lost,
            message_count=self.message_count,
            start_ns=self.start_ns,
            end_ns=self.end_ns,
            duration_s=self.duration_s,
        )
        return json.dumps(data, indent=2)


def _files_of(path: Path) -> list[Path]:
    if path.is_dir():
        files = bag_files(path)
        if not files:
            raise BagError(f"'{path}' has no .mcap files")
        return files
    if path.suffix == ".mcap" and path.is_file():
        return [path]
    raise BagError(f"'{path}' is neither a bag directory nor an .mcap file")


def summarize(path: Path) -> BagSummary:
    """Read a bag's topics, counts, message times and size.

    Raises:
        BagError: the path is not a bag, or a file was not finalised (recorder killed: recover
            it with ``mrr bag-info --recover``).
    """
    path = Path(path)
    files = _files_of(path)
    topics: dict[str, TopicSummary] = {}
    profile = library = distro = ""
    custom_data: dict[str, str] | None = None
    for f in files:
        if not is_finalised(f):
            raise BagError(
                f"'{f}' was not finalised (the recorder was killed?); "
                f"run `{mrr_command('bag-info', '--recover', path)}` to recover every "
                "complete chunk"
            )
        try:
            with f.open("rb") as stream:
                reader = make_reader(stream)
                header = reader.get_header()
                profile, library = header.profile, header.library
                summary = reader.get_summary()
                assert summary is not None  # finalised files have one
                for channel in summary.channels.values():
                    schema = summary.schemas.get(channel.schema_id)
                    topics.setdefault(
                        channel.topic, TopicSummary(channel.topic, schema.name if schema else "")
                    )
                for _schema, channel, message in reader.iter_messages(log_time_order=False):
                    t = topics[channel.topic]
                    if t.count == 0 or message.log_time < t.first_ns:
                        t.first_ns = message.log_time
                    t.last_ns = max(t.last_ns, message.log_time)
                    t.count += 1
                for meta in reader.iter_metadata():
                    if meta.name == "rosbag2" and not distro:
                        import yaml

                        text = meta.metadata.get("serialized_metadata", "")
                        distro = str((yaml.safe_load(text) or {}).get("ros_distro", ""))
                    if meta.name == "rosbag2":  # the last file's holds the latest counts
                        custom_data = _custom_data_of(meta.metadata.get("serialized_metadata"))
        except (McapError, OSError, ValueError) as exc:
            raise BagError(f"cannot read '{f}': {exc}") from exc
    size = sum(f.stat().st_size for f in files)
    if path.is_dir() and (path / "metadata.yaml").is_file():
        try:
            text = (path / "metadata.yaml").read_text(encoding="utf-8")
            custom_data = BagMetadata.from_yaml(text).custom_data
        except (OSError, MrrError) as exc:
            raise BagError(f"cannot read '{path / 'metadata.yaml'}': {exc}") from exc
    try:
        loss = loss_from_custom_data(custom_data)
    except ValueError as exc:
        raise BagError(f"'{path}': {exc}") from exc
    return BagSummary(
        path=path,
        files=files,
        size_bytes=size,
        profile=profile,
        library=library,
        ros_distro=distro,
        topics=sorted(topics.values(), key=lambda t: t.name),
        loss=loss,
    )


def _custom_data_of(serialized: str | None) -> dict[str, str] | None:
    """``custom_data`` of a rosbag2 record's serialized metadata (None if it has none)."""
    import yaml

    try:
        data = yaml.safe_load(serialized or "") or {}
    except yaml.YAMLError:
        return None
    custom = data.get("custom_data") if isinstance(data, dict) else None
    return {str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else None


def _human_size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n:.1f} GiB"


def _stamp(ns: int) -> str:
    when = datetime.fromtimestamp(ns * 1e-9, tz=UTC)
    return f"{when:%Y-%m-%d %H:%M:%S.%f} UTC ({ns * 1e-9:.9f})"


def format_summary(s: BagSummary) -> str:
    """Human-readable report, in the layout of ``ros2 bag info``."""
    width = max((len(t.name) for t in s.topics), default=5)
    type_width = max((len(t.type) for t in s.topics), default=4)
    lines = [
        f"Files:             {', '.join(p.name for p in s.files)}",
        f"Bag size:          {_human_size(s.size_bytes)}",
        "Storage id:        mcap",
        f"Profile / library: {s.profile} / {s.library}",
        f"ROS Distro:        {s.ros_distro or 'unknown'}",
        f"Duration:          {s.duration_s:.3f} s",
        f"Start:             {_stamp(s.start_ns)}",
        f"End:               {_stamp(s.end_ns)}",
        f"Messages:          {s.message_count}",
        "Topic information:",
    ]
    for t in s.topics:
        lines.append(
            f"  {t.name:<{width}}  {t.type:<{type_width}}  {t.count:>8} msgs  {t.rate_hz:9.2f} Hz"
        )
    lines.extend(_loss_lines(s))
    return "\n".join(lines)


def _loss_lines(s: BagSummary) -> list[str]:
    """The recorder's loss report: a total, then one line per topic that lost messages."""
    if s.loss is None:
        return ["Lost:              not counted (no mrr recorder loss report in the bag)"]
    losing = {name: t for name, t in s.loss.items() if t.lost}
    if not losing:
        return ["Lost:              0 (the recorder counted no missed, overflowed or unwritten)"]
    width = max(len(name) for name in losing)
    lines = [f"Lost:              {s.lost} messages (the recorder's count)"]
    for name, t in sorted(losing.items()):
        checked = "" if t.sequence_checked else "  (several publishers: sequence gaps unchecked)"
        lines.append(
            f"  {name:<{width}}  {t.lost:>8} lost: missed {t.missed}, "
            f"queue overflow {t.queue_overflow}, write errors {t.write_errors}{checked}"
        )
    return lines
