// A transition edge: a cubic curve from the source's right handle to the target's left
// handle, bent by `data.offset` px so that parallel transitions (an `after` and an event
// between the same states) stay apart; backward transitions go below, self-transitions
// loop above the state. The label sits at the curve's middle.
import { BaseEdge, type Edge, type EdgeProps } from "@xyflow/react";

export type TransitionEdge = Edge<{ offset: number }, "transition">;

/** The path and its midpoint (t = 1/2 of the cubic: (P0 + 3 P1 + 3 P2 + P3) / 8). */
export function transitionPath(sx: number, sy: number, tx: number, ty: number, offset: number, self: boolean): [string, number, number] {
  let c1x: number, c1y: number, c2x: number, c2y: number;
  if (self) {
    const up = 90 + Math.abs(offset);
    [c1x, c1y, c2x, c2y] = [sx + 70, sy - up, tx - 70, ty - up];
  } else if (tx >= sx) {
    const dx = Math.max(40, (tx - sx) / 2);
    [c1x, c1y, c2x, c2y] = [sx + dx, sy + offset, tx - dx, ty + offset];
  } else {
    const down = 110 + offset;
    [c1x, c1y, c2x, c2y] = [sx + 90, sy + down, tx - 90, ty + down];
  }
  const path = `M ${sx},${sy} C ${c1x},${c1y} ${c2x},${c2y} ${tx},${ty}`;
  return [path, (sx + 3 * c1x + 3 * c2x + tx) / 8, (sy + 3 * c1y + 3 * c2y + ty) / 8];
}

export function TransitionEdgeView(props: EdgeProps<TransitionEdge>) {
  const { sourceX, sourceY, targetX, targetY, source, target, data } = props;
  const [path, labelX, labelY] = transitionPath(sourceX, sourceY, targetX, targetY, data?.offset ?? 0, source === target);
  return (
    <BaseEdge id={props.id} path={path} markerEnd={props.markerEnd} style={props.style} interactionWidth={16}
      label={props.label} labelX={labelX} labelY={labelY} labelStyle={props.labelStyle} labelShowBg
      labelBgStyle={props.labelBgStyle} labelBgPadding={props.labelBgPadding} labelBgBorderRadius={3} />
  );
}
