"""Results of a Table IV run: per-row attempt outcomes, the printed lines, JSON for the reports."""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import asdict, dataclass, field

from evaluation.paper_reference import ALL_CONTINUOUSLY
from evaluation.protocol import AttemptPlan
from evaluation.scoring import OUTCOMES as SCORED_OUTCOMES
from evaluation.scoring import AttemptResult

# What a row line counts: the scorer's outcomes, then attempts that could not run.
OUTCOMES = (*SCORED_OUTCOMES, "error")


@dataclass(frozen=True)
class AttemptRecord:
    plan: AttemptPlan
    result: AttemptResult | None  # None: the attempt could not run (error says why)
    error: str = ""

    @property
    def outcome(self) -> str:
        return self.result.outcome if self.result is not None else "error"


@dataclass
class RowResult:
    row: str
    course: str
    sim: str
    attempts: list[AttemptRecord] = field(default_factory=list)
    wall_s: float = 0.0

    @property
    def successes(self) -> int:
        return sum(a.outcome == "success" for a in self.attempts)

    @property
    def success_rate(self) -> float:
        """Successes over attempts; an attempt that could not run counts as a failure."""
        return self.successes / len(self.attempts) if self.attempts else math.nan

    def outcome_counts(self) -> dict[str, int]:
        counts = Counter(a.outcome for a in self.attempts)
        return {name: counts.get(name, 0) for name in OUTCOMES}

    def rate_text(self) -> str:
        """The rate as the reports show it: '90% (9/10)'."""
        return f"{100 * self.success_rate:.0f}% ({self.successes}/{len(self.attempts)})"

    def failures_text(self, skip: tuple[str, ...] = ()) -> str:
        """Failed attempts by outcome, e.g. 'base_contact 3, stuck 7' ('' for none), less `skip`."""
        counts = self.outcome_counts()
        return ", ".join(f"{name} {n}" for name, n in counts.items() if n and name not in ("success", *skip))

    def line(self) -> str:
        counts = self.outcome_counts()
        times = [a.result.time_to_goal_s for a in self.attempts if a.outcome == "success"]
        mean_time = f"{sum(times) / len(times):.1f}" if times else "nan"
        finals = [a.result.final_distance_to_goal_m for a in self.attempts if a.result is not None]
        mean_final = f"{sum(finals) / len(finals):.2f}" if finals else "nan"
        errors = [a.error for a in self.attempts if a.error]
        tail = f" first_error={errors[0]!r}" if errors else ""
        return (
            f"row={self.row} course={self.course} success={self.success_rate:.2f} "
            f"({self.successes}/{len(self.attempts)}) "
            + " ".join(f"{k}={v}" for k, v in counts.items())
            + f" mean_time_to_goal_s={mean_time} mean_final_distance_m={mean_final}"
            + f" wall_s={self.wall_s:.0f}{tail}"
        )

    def to_json(self) -> dict:
        return {
            "row": self.row,
            "course": self.course,
            "sim": self.sim,
            "success_rate": self.success_rate,
            "wall_s": self.wall_s,
            "attempts": [
                {
                    "plan": asdict(a.plan),
                    "result": asdict(a.result) if a.result is not None else None,
                    "error": a.error,
                }
                for a in self.attempts
            ],
        }

    @staticmethod
    def from_json(data: dict) -> RowResult:
        attempts = []
        for a in data["attempts"]:
            plan = dict(a["plan"])
            plan["start_pose"] = tuple(plan["start_pose"])
            result = AttemptResult(**a["result"]) if a["result"] is not None else None
            attempts.append(AttemptRecord(AttemptPlan(**plan), result, a.get("error", "")))
        return RowResult(data["row"], data["course"], data["sim"], attempts, float(data.get("wall_s", 0.0)))


def summary_line(policy: str, sim: str, rows: list[RowResult], course: RowResult | None = None) -> str:
    """The run's last line; all_continuously_success is nan when that Table IV row was not run.

    With `course` (table_iv --course: the row of a user's course, not among `rows`) the line
    goes on with `course=NAME course_success=RATE`, that row's success rate.
    """
    rate = next((r.success_rate for r in rows if r.row == ALL_CONTINUOUSLY), math.nan)
    line = f"policy={policy} sim={sim} all_continuously_success={rate:.2f}"
    if course is not None:
        line += f" course={course.row} course_success={course.success_rate:.2f}"
    return line
