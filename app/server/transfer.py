"""An import's body (an export's JSON, ``armpendant/1``) and its size cap: read by the
router (``POST /import``) and parsed in a compute-pool process (``compute.import_job``)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

IMPORT_MAX_BYTES = 32 * 2**20  # an export of 50,000 positions, pretty-printed, is ~12 MiB


class ImportIn(BaseModel):
    model_config = ConfigDict(extra="ignore")  # e.g. an export's "exported_at"
    format: str | None = Field(None, description='an export\'s "armpendant/1"; omitted: the same')
    positions: list[dict[str, Any]] = []
    programs: list[dict[str, Any]] = []
    on_conflict: Literal["error", "replace", "skip"] = Field(
        "error", description="a name that exists: refuse all, overwrite it, or keep it"
    )
