// The "skills off" banner. While the project's skill files fail the engine's checks the
// session runs its tasks without a supervisor; GET /api/skills says so (`off`: "skills off:
// N problems in skills/…", `problems`: file:line:column messages). Fixing the files in the
// skill editor reloads the skills, which changes the scene version: the banner asks again
// and goes away.
import { useEffect, useState } from "react";
import { api } from "../api";

interface SkillsStatus { present: boolean; off?: string | null; problems?: string[] }

export function SkillsOffBanner({ sceneVersion }: { sceneVersion: number | undefined }) {
  const [status, setStatus] = useState<SkillsStatus | null>(null);
  useEffect(() => {
    let current = true;
    api<SkillsStatus>("GET", "/api/skills").then((s) => { if (current) setStatus(s); }).catch(() => undefined);
    return () => { current = false; };
  }, [sceneVersion]);
  if (!status?.off) return null;
  const problems = status.problems ?? [];
  return (
    <div className="banner skills-off" role="status" data-testid="skills-off" style={{ background: "#fff4e0", color: "#7a4b00", borderBottomColor: "#f0cf8f" }}>
      <details>
        <summary><b>{status.off}</b> — the tasks run without their skills; fix the files in the Skills workspace to turn them on</summary>
        <ul style={{ margin: "4px 0 0", paddingLeft: 18, fontFamily: "monospace", fontSize: 12 }}>
          {problems.map((p, k) => <li key={k}>{p}</li>)}
        </ul>
      </details>
    </div>
  );
}
