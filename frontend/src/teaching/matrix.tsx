// Readable matrices for teaching mode: row and column labels, units, the cells' values as
// text (each cell carries data-cell="row,col" so that tests and tutorials can point at it).
import type { ReactNode } from "react";
import { fmt, type Num } from "./types";

export interface MatrixProps {
  testid: string;
  /** row labels (feature coordinates, outputs, joints) */
  rows: ReactNode[];
  /** column labels */
  cols: ReactNode[];
  /** optional header row above the columns: [label, span] groups (robot names) */
  groups?: [string, number][];
  values: Num[][];
  /** the corner cell (what the rows are) */
  corner?: ReactNode;
  /** per-row unit, shown in a last column */
  rowUnits?: string[];
  /** per-row class (e.g. the selected task's rows) */
  rowClass?: (row: number) => string;
  /** per-cell class (e.g. entries that should be ≈ 0) */
  cellClass?: (row: number, col: number) => string;
  caption?: ReactNode;
}

export function Matrix({ testid, rows, cols, groups, values, corner, rowUnits, rowClass, cellClass, caption }: MatrixProps) {
  return (
    <table className="teach-matrix" data-testid={testid}>
      {caption && <caption>{caption}</caption>}
      <thead>
        {groups && groups.length > 1 && (
          <tr className="groups"><th />{groups.map(([label, span], i) => <th key={i} colSpan={span}>{label}</th>)}{rowUnits && <th />}</tr>
        )}
        <tr><th className="corner">{corner}</th>{cols.map((c, i) => <th key={i} data-col={i}>{c}</th>)}{rowUnits && <th className="unit">unit</th>}</tr>
      </thead>
      <tbody>
        {values.map((row, r) => (
          <tr key={r} className={rowClass?.(r) ?? ""}>
            <th className="rowlabel" data-row={r}>{rows[r]}</th>
            {row.map((v, c) => <td key={c} data-cell={`${r},${c}`} className={cellClass?.(r, c) ?? ""} title={v === null ? "" : String(v)}>{fmt(v)}</td>)}
            {rowUnits && <td className="unit">{rowUnits[r]}</td>}
          </tr>
        ))}
      </tbody>
    </table>
  );
}

/** Column groups of stacked joints by robot ("LeftArm.panda_joint1" …). */
export function jointGroups(joints: string[]): [string, number][] {
  const groups: [string, number][] = [];
  for (const j of joints) {
    const robot = j.includes(".") ? j.slice(0, j.indexOf(".")) : "";
    const last = groups[groups.length - 1];
    if (last && last[0] === robot) last[1] += 1; else groups.push([robot, 1]);
  }
  return groups;
}

/** A signed horizontal bar of v against a scale (for the per-joint contributions). */
export function Bar({ v, scale }: { v: Num; scale: number }) {
  const x = v === null || !scale ? 0 : Math.max(-1, Math.min(1, v / scale));
  return (
    <span className="teach-bar" aria-hidden>
      <span className={x >= 0 ? "pos" : "neg"} style={{ width: `${Math.abs(x) * 50}%`, left: x >= 0 ? "50%" : `${50 - Math.abs(x) * 50}%` }} />
    </span>
  );
}
