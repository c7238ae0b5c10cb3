"""Where the project's shipped files are (no imports: the CLI's parser needs them in a blink)."""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_ROCKET = REPO_ROOT / "aircraft" / "tell" / "rocket.toml"
