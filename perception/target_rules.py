"""The ways a user can name the target: the one registry that the config's `perception.target.rule`
and the CLI's `--target-rule` choices come from. Names and summaries only, so that validating a
config or building the CLI imports nothing heavy; `perceive.assemble` applies the rule."""

from __future__ import annotations

TARGET_RULES: dict[str, str] = {
    "color": "the detection of the configured colour (perception.target.color)",
    "nearest": "the detection nearest to a position (perception.target.position)",
    "image": "the detection whose visible surface matches a photo (--target-image or perception.target.image)",
}
