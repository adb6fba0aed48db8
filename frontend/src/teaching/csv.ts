// The numbers of one Teach step as CSV: one block per table (a title line, a header, rows),
// blank lines between blocks; full precision, units in the headers; open bounds empty.
import type { Num, TeachingTick } from "./types";

function cell(v: Num | string | undefined): string {
  if (v === null || v === undefined) return "";
  const text = typeof v === "number" ? String(v) : v;
  return /[",\n]/.test(text) ? `"${text.replace(/"/g, '""')}"` : text;
}

function block(title: string, header: string[], rows: (Num | string)[][]): string {
  return [cell(title), header.map(cell).join(","), ...rows.map((r) => r.map(cell).join(","))].join("\n");
}

/** The tick's tables as CSV text (what the Teach workspace shows for its task). */
export function tickCsv(data: TeachingTick): string {
  const t = data.task;
  const blocks: string[] = [
    block(`iTaSC Studio teaching tick ${data.tick + 1}`, ["t [s]", "task", "priority", "solver"], [[data.time, t.name, t.priority, data.solver]]),
  ];
  if (t.vkc) {
    blocks.push(block(`VKC ${t.vkc}: feature coordinates chi_f`, ["feature", "unit", "value"], t.feature_names.map((n, i) => [n, t.feature_units[i], t.chi_f[i]])));
    blocks.push(block(`Jf: the twist of o2 w.r.t. o1 in o2 per unit feature velocity`, ["row", ...t.feature_names], t.Jf.map((r, i) => [t.Jf_rows[i], ...r])));
  }
  blocks.push(block(`CC ${t.name}`, ["output", "kind", "unit", "y", "yd", "yd_dot [unit/s]", "yd - y", "ydot_desired [unit/s]", "Wy"],
    t.outputs.map((o, i) => [o, t.output_kinds[i], t.output_units[i], t.y[i], t.yd[i], t.yd_dot[i], t.error[i], t.ydot_desired[i], t.wy[i]])));
  blocks.push(block(`A: the rows of ${t.name} on level ${t.level + 1} [unit of y / unit of q]`, ["output", ...data.joints], t.A.map((r, i) => [t.outputs[i], ...r])));
  blocks.push(block("contribution of each priority level to qdot", ["joint", "unit", ...data.levels.map((l) => `level ${l.index + 1} (priority ${l.priority})`), "sum", "qdot of the tick"],
    data.joints.map((j, k) => [j, `${data.joint_units[k]}/s`, ...data.levels.map((l) => l.delta_qdot[k]), data.qdot_sum[k], data.qdot[k]])));
  for (const l of data.levels) {
    blocks.push(block(`level ${l.index + 1} (priority ${l.priority}): stacked rows`, ["row", "inequality", "ydot_desired", "Wy", "ydot_min", "ydot_max", "A qdot"],
      l.rows.map((r, i) => [r, l.inequality[i] ? "yes" : "no", l.ydot[i], l.wy[i], l.inequality[i] ? l.ydot_min[i] : null, l.inequality[i] ? l.ydot_max[i] : null, l.achieved[i]])));
  }
  return blocks.join("\n\n") + "\n";
}
