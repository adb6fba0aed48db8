// The FSM graph of one machine (or of one composite state's sub-states): states as nodes,
// transitions as edges labelled with event / after / guard, laid out by dagre. Dragging
// from a state's right handle to another state creates a transition. Live: the active
// states are highlighted, a taken transition flashes and then stays tinted as the one
// taken last until its machine takes another.
import { useCallback, useEffect, useMemo, useState } from "react";
import dagre from "@dagrejs/dagre";
import { Background, Controls, Handle, MarkerType, Position, ReactFlow, type Connection, type Node, type NodeChange, type NodeProps, type ReactFlowInstance } from "@xyflow/react";
import "@xyflow/react/dist/style.css";
import { TransitionEdgeView, type TransitionEdge } from "./Edge";
import { ANYWHERE, findState, initialOf, statesIn, transitionLabel } from "./model";
import type { SkillMachine, SkillSelection } from "./types";

const NODE_W = 210;
const NODE_H = 70;

interface StateNodeData extends Record<string, unknown> {
  name: string; initial: boolean; final: boolean; end: boolean; active: boolean; children: number;
  actions: string; anywhere: boolean; open: (name: string) => void;
}
type StateNode = Node<StateNodeData, "skillState">;

function StateNodeView({ data, selected }: NodeProps<StateNode>) {
  const cls = ["skill-node", data.active ? "active" : "", selected ? "selected" : "", data.final ? "final" : "", data.end ? "end" : "", data.anywhere ? "anywhere" : ""].join(" ");
  return (
    <div className={cls} data-testid={`skill-node-${data.name}`} data-active={data.active ? "true" : "false"} title={data.actions || data.name}>
      {!data.anywhere && <Handle type="target" position={Position.Left} />}
      <div className="skill-node-name">{data.initial && <span className="skill-initial" title="initial state">▶</span>}{data.anywhere ? "from anywhere" : data.name}{data.final && <span className="muted"> (final)</span>}{data.end && <span className="skill-end" data-testid={`skill-end-${data.name}`} title="an intended end: the FSM rests here on purpose">{data.active ? " ✓ done" : " (end)"}</span>}</div>
      {data.actions && <div className="skill-node-actions">{data.actions}</div>}
      {data.children > 0 && <button className="small skill-open" onClick={(e) => { e.stopPropagation(); data.open(data.name); }} data-testid={`skill-open-${data.name}`}>open ▸ {data.children} sub-states</button>}
      <Handle type="source" position={Position.Right} data-testid={`skill-handle-${data.name}`} />
    </div>
  );
}

const nodeTypes = { skillState: StateNodeView };
const edgeTypes = { transition: TransitionEdgeView };
const PARALLEL_PX = 46;

function summary(entry: { action: string; args: Record<string, unknown> }[]): string {
  return entry.map((a) => (a.action === "send" ? `send ${String(a.args.event ?? "")}` : a.action)).join(", ");
}

/** Positions in rows of `columns`, in order (for long chains: the lifecycle FSMs). */
function gridLayout(ids: string[], columns: number): Record<string, { x: number; y: number }> {
  const out: Record<string, { x: number; y: number }> = {};
  ids.forEach((id, i) => { out[id] = { x: (i % columns) * (NODE_W + 150), y: Math.floor(i / columns) * (NODE_H + 70) }; });
  return out;
}

/** Positions of the nodes by dagre (left to right). */
function layout(ids: string[], links: [string, string][]): Record<string, { x: number; y: number }> {
  const g = new dagre.graphlib.Graph({ multigraph: true });
  g.setGraph({ rankdir: "LR", nodesep: 50, ranksep: 120, marginx: 20, marginy: 20 });
  g.setDefaultEdgeLabel(() => ({}));
  for (const id of ids) g.setNode(id, { width: NODE_W, height: NODE_H });
  links.forEach(([a, b], i) => { if (a !== b) g.setEdge(a, b, {}, `e${i}`); });
  dagre.layout(g);
  const out: Record<string, { x: number; y: number }> = {};
  for (const id of ids) { const n = g.node(id); out[id] = { x: n.x - NODE_W / 2, y: n.y - NODE_H / 2 }; }
  return out;
}

export interface GraphProps {
  machine: SkillMachine;
  scope: string | null;
  selection: SkillSelection | null;
  select: (s: SkillSelection) => void;
  openScope: (name: string) => void;
  connect?: (source: string | null, target: string) => void;
  active: Set<string>;
  flashing: Set<string>;
  /** The transitions taken last (marked until their machine takes another one). */
  lastTaken?: Set<string>;
  readOnly?: boolean;
}

export function SkillGraph({ machine, scope, selection, select, openScope, connect, active, flashing, lastTaken, readOnly }: GraphProps) {
  const states = statesIn(machine, scope);
  const scopeInitial = initialOf(states, scope === null ? machine.initial : findState(machine, scope)?.initial ?? null);
  const names = new Set(states.map((s) => s.name));
  const showAnywhere = scope === null && machine.transitions.length > 0;
  const structure = JSON.stringify([states.map((s) => [s.name, s.transitions.map((t) => t.target)]), showAnywhere ? machine.transitions.map((t) => t.target) : []]);
  const [dragged, setDragged] = useState<Record<string, { x: number; y: number }>>({});
  // measured sizes (React Flow measures the nodes; the node objects are rebuilt at every
  // render, e.g. each live frame, so the sizes are handed back or the nodes would hide)
  const [measured, setMeasured] = useState<Record<string, { width: number; height: number }>>({});
  const auto = useMemo(() => {
    if (readOnly) return gridLayout([...states.map((s) => s.name), ...(showAnywhere ? [ANYWHERE] : [])], 3);
    const ids = [...(showAnywhere ? [ANYWHERE] : []), ...states.map((s) => s.name)];
    const links: [string, string][] = [];
    for (const s of states) for (const t of s.transitions) if (t.target && names.has(t.target)) links.push([s.name, t.target]);
    if (showAnywhere) for (const t of machine.transitions) if (t.target && names.has(t.target)) links.push([ANYWHERE, t.target]);
    return layout(ids, links);
    // eslint-disable-next-line react-hooks/exhaustive-deps
  }, [structure, readOnly]);
  const key = `${machine.file}|${scope ?? ""}`;
  const [flow, setFlow] = useState<ReactFlowInstance<StateNode, TransitionEdge> | null>(null);
  // the layout changed (a state or transition added or removed): show the whole graph
  useEffect(() => {
    if (!flow) return;
    const timer = window.setTimeout(() => { void flow.fitView({ padding: 0.25, maxZoom: 1.1, duration: 200 }); }, 30);
    return () => window.clearTimeout(timer);
  }, [flow, structure]);
  const position = (id: string) => dragged[`${key}|${id}`] ?? auto[id] ?? { x: 0, y: 0 };

  const nodes: StateNode[] = [];
  if (showAnywhere) nodes.push({ id: ANYWHERE, type: "skillState", position: position(ANYWHERE), selected: false, draggable: true, measured: measured[ANYWHERE], initialWidth: 130, initialHeight: NODE_H, data: { name: ANYWHERE, initial: false, final: false, end: false, active: false, children: 0, actions: "", anywhere: true, open: openScope } });
  for (const s of states) {
    nodes.push({
      id: s.name, type: "skillState", position: position(s.name), measured: measured[s.name], initialWidth: NODE_W, initialHeight: NODE_H,
      selected: selection?.kind === "state" && selection.name === s.name,
      data: { name: s.name, initial: s.name === scopeInitial, final: s.final, end: s.end === true, active: active.has(s.name), children: s.states.length, actions: summary(s.entry), anywhere: false, open: openScope },
    });
  }
  const edges: TransitionEdge[] = [];
  const pairCount: Record<string, number> = {};
  const pairTotal: Record<string, number> = {};
  const pairOf = (a: string, b: string) => (a < b ? `${a}->${b}` : `${b}->${a}`);
  for (const s of states) for (const t of s.transitions) if (t.target && names.has(t.target)) pairTotal[pairOf(s.name, t.target)] = (pairTotal[pairOf(s.name, t.target)] ?? 0) + 1;
  if (showAnywhere) for (const t of machine.transitions) if (t.target && names.has(t.target)) pairTotal[pairOf(ANYWHERE, t.target)] = (pairTotal[pairOf(ANYWHERE, t.target)] ?? 0) + 1;
  const addEdges = (source: string, list: typeof machine.transitions, stateName: string | null) => {
    list.forEach((t, i) => {
      if (!t.target || !names.has(t.target)) return;
      const id = `t:${stateName ?? ANYWHERE}:${i}`;
      const pair = pairOf(source, t.target);
      const k = (pairCount[pair] = (pairCount[pair] ?? 0) + 1) - 1;
      const offset = (k - ((pairTotal[pair] ?? 1) - 1) / 2) * PARALLEL_PX;
      const isSelected = selection?.kind === "transition" && selection.state === stateName && selection.index === i;
      const flash = flashing.has(id);
      const taken = lastTaken?.has(id) ?? false;
      edges.push({
        id, source, target: t.target, label: transitionLabel(t), selected: isSelected,
        type: "transition",
        animated: flash,
        className: `skill-edge${flash ? " flash" : ""}${taken ? " last-taken" : ""}${isSelected ? " selected" : ""}`,
        markerEnd: { type: MarkerType.ArrowClosed, width: 18, height: 18, color: flash ? "#e8710a" : "#5f6b7c" },
        style: { stroke: flash ? "#e8710a" : isSelected ? "#2f6fde" : taken ? "#c9874a" : "#5f6b7c", strokeWidth: flash || isSelected ? 3 : taken ? 2 : 1.5 },
        labelStyle: { fontSize: 11, fill: flash ? "#b35300" : "#1d2330", fontWeight: flash ? 700 : 400 },
        labelBgStyle: { fill: flash ? "#fff0db" : "#ffffff", fillOpacity: 0.95 },
        labelBgPadding: [4, 2],
        data: { offset },
      });
    });
  };
  for (const s of states) addEdges(s.name, s.transitions, s.name);
  if (showAnywhere) addEdges(ANYWHERE, machine.transitions, null);

  const onNodesChange = useCallback((changes: NodeChange<StateNode>[]) => {
    const moved: Record<string, { x: number; y: number }> = {};
    const sizes: Record<string, { width: number; height: number }> = {};
    for (const c of changes) {
      if (c.type === "position" && c.position) moved[`${key}|${c.id}`] = c.position;
      if (c.type === "dimensions" && c.dimensions) sizes[c.id] = c.dimensions;
    }
    if (Object.keys(moved).length) setDragged((d) => ({ ...d, ...moved }));
    if (Object.keys(sizes).length) setMeasured((m) => ({ ...m, ...sizes }));
  }, [key]);
  const onConnect = useCallback((c: Connection) => {
    if (readOnly || !connect || !c.target || c.target === ANYWHERE) return;
    connect(c.source === ANYWHERE ? null : c.source, c.target);
  }, [connect, readOnly]);

  return (
    <div className="skill-graph" data-testid="skill-graph">
      <ReactFlow
        key={key}
        nodes={nodes} edges={edges} nodeTypes={nodeTypes} edgeTypes={edgeTypes}
        onNodesChange={onNodesChange}
        onConnect={onConnect}
        onInit={setFlow}
        onNodeClick={(_e, n) => { if (n.id !== ANYWHERE) select({ kind: "state", name: n.id }); else select({ kind: "machine" }); }}
        onNodeDoubleClick={(_e, n) => { const s = states.find((x) => x.name === n.id); if (s && s.states.length) openScope(s.name); }}
        onEdgeClick={(_e, edge) => { const [, st, idx] = edge.id.split(":"); select({ kind: "transition", state: st === ANYWHERE ? null : st, index: Number(idx) }); }}
        onPaneClick={() => select({ kind: "machine" })}
        nodesConnectable={!readOnly}
        deleteKeyCode={null}
        fitView fitViewOptions={{ padding: 0.25, maxZoom: 1.1 }}
        minZoom={0.2}
        proOptions={{ hideAttribution: true }}
      >
        <Background gap={16} size={1} />
        <Controls showInteractive={false} />
      </ReactFlow>
    </div>
  );
}
