// A select with a search box (a combobox): typing filters the options, a click, Enter or the
// arrow keys pick one. Only an option can be chosen; a person never has to type a name blind.
import { useState } from "react";

export function SearchSelect({ id, value, options, onChange, placeholder, invalid }: {
  id: string; value: string; options: string[]; onChange: (value: string) => void;
  placeholder?: string; invalid?: boolean;
}) {
  const [query, setQuery] = useState<string | null>(null); // null: not searching
  const [open, setOpen] = useState(false);
  const [active, setActive] = useState(0);
  const q = (query ?? "").trim().toLowerCase();
  const matches = options.filter((o) => o.toLowerCase().includes(q));
  const pick = (o: string) => { onChange(o); setQuery(null); setOpen(false); };
  return (
    <div className="search-select" data-testid={`${id}-search`}>
      <input id={id} type="text" role="combobox" aria-expanded={open} aria-controls={`${id}-list`} aria-autocomplete="list" autoComplete="off"
        aria-invalid={invalid} value={query ?? value} placeholder={placeholder ?? (options.length ? `choose or type to search (${options.length})` : "nothing to choose yet")}
        onFocus={() => { setOpen(true); setActive(0); }}
        onClick={() => setOpen(true)}
        onChange={(e) => { setQuery(e.target.value); setOpen(true); setActive(0); }}
        onKeyDown={(e) => {
          if (e.key === "ArrowDown") { e.preventDefault(); setOpen(true); setActive((a) => Math.min(a + 1, matches.length - 1)); }
          else if (e.key === "ArrowUp") { e.preventDefault(); setActive((a) => Math.max(a - 1, 0)); }
          else if (e.key === "Enter" && open && matches[active] !== undefined) { e.preventDefault(); e.stopPropagation(); pick(matches[active]); }
          else if (e.key === "Escape") { setQuery(null); setOpen(false); }
        }}
        onBlur={() => { if (query !== null && options.includes(query.trim())) onChange(query.trim()); setQuery(null); setOpen(false); }} />
      {open && (
        <ul className="search-options" id={`${id}-list`} role="listbox">
          {matches.length === 0 && <li className="muted">no match{q ? ` for "${q}"` : ""}</li>}
          {matches.map((o, i) => (
            <li key={o} role="option" aria-selected={o === value} data-option={o} className={`${i === active ? "active" : ""} ${o === value ? "chosen" : ""}`}
              onMouseDown={(e) => { e.preventDefault(); pick(o); }} onMouseEnter={() => setActive(i)}>{o}</li>
          ))}
        </ul>
      )}
    </div>
  );
}
