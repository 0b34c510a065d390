// ThinkBot episode viewer: an episode table and a step-by-step player of recorded traces
// (thinkbot.agent.trace). No libraries, no network beyond this page's own trace files.
"use strict";
(function () {
  const DATA = JSON.parse(document.getElementById("thinkbot-data").textContent);
  const STYLE = DATA.style;
  const NAV = new Set(["MoveAhead", "RotateLeft", "RotateRight"]);
  const $ = (sel, root) => (root || document).querySelector(sel);
  const el = (tag, cls, text) => {
    const e = document.createElement(tag);
    if (cls) e.className = cls;
    if (text !== undefined) e.textContent = text;
    return e;
  };

  // -- traces: embedded in the page (--html) or fetched from the server (thinkbot view) ----
  const fetched = new Map();
  function loadTrace(i) {
    if (DATA.traces) return Promise.resolve(DATA.traces[i]);
    if (!fetched.has(i)) {
      fetched.set(i, fetch("trace/" + i + ".json").then((r) => {
        if (!r.ok) throw new Error("trace " + i + ": HTTP " + r.status);
        return r.json();
      }));
    }
    return fetched.get(i);
  }

  // -- the episode table ------------------------------------------------------------------
  const rows = DATA.index.map((r) => Object.assign({}, r, {
    path_ratio: r.expert_len > 0 ? r.path_len / r.expert_len : 0,
  }));
  let sortKey = "success";
  let sortAsc = true; // failures first
  let selected = null;

  function compareRows(a, b) {
    let x = a[sortKey];
    let y = b[sortKey];
    if (typeof x === "boolean") { x = +x; y = +y; }
    if (x === null || x === undefined) x = "";
    if (y === null || y === undefined) y = "";
    let c = typeof x === "number" ? x - y : String(x).localeCompare(String(y));
    if (c === 0) c = String(a.id).localeCompare(String(b.id)) || a.ablation.localeCompare(b.ablation);
    return sortAsc ? c : -c;
  }

  function visibleRows() {
    const outcome = $("#filter-outcome").value;
    const ablation = $("#filter-ablation").value;
    const text = $("#filter-text").value.trim().toLowerCase();
    return rows.filter((r) => {
      if (outcome === "failed" && r.success) return false;
      if (outcome === "succeeded" && !r.success) return false;
      if (ablation && r.ablation !== ablation) return false;
      if (text) {
        const hay = [r.id, r.task_type, r.split, r.ablation, r.failure || ""].join(" ").toLowerCase();
        if (!hay.includes(text)) return false;
      }
      return true;
    }).sort(compareRows);
  }

  function renderTable() {
    const body = $("#episode-table tbody");
    body.textContent = "";
    const shown = visibleRows();
    for (const r of shown) {
      const tr = el("tr");
      tr.dataset.index = r.index;
      if (selected === r.index) tr.classList.add("selected");
      const gcText = r.gc_total ? r.gc_satisfied + "/" + r.gc_total : "-";
      const cells = [
        r.id, r.task_type, r.split, r.ablation, null, gcText,
        r.path_len + " / " + r.expert_len, r.failure || "",
      ];
      cells.forEach((c, k) => {
        const td = el("td", k === 7 ? "reason" : "");
        if (k === 4) {
          td.textContent = r.success ? "yes" : "no";
          td.className = r.success ? "ok" : "fail";
        } else {
          td.textContent = c;
        }
        tr.appendChild(td);
      });
      tr.addEventListener("click", () => openEpisode(r.index, undefined, 0));
      body.appendChild(tr);
    }
    $("#row-count").textContent = shown.length + " of " + rows.length + " shown";
    for (const th of document.querySelectorAll("#episode-table th")) {
      th.classList.toggle("sorted", th.dataset.key === sortKey);
      th.classList.toggle("asc", th.dataset.key === sortKey && sortAsc);
    }
  }

  function setupTable() {
    const ablations = [...new Set(rows.map((r) => r.ablation))].sort();
    for (const a of ablations) $("#filter-ablation").appendChild(el("option", "", a)).value = a;
    for (const id of ["#filter-outcome", "#filter-ablation", "#filter-text"]) {
      $(id).addEventListener("input", renderTable);
    }
    for (const th of document.querySelectorAll("#episode-table th")) {
      th.addEventListener("click", () => {
        if (sortKey === th.dataset.key) sortAsc = !sortAsc;
        else { sortKey = th.dataset.key; sortAsc = true; }
        renderTable();
      });
    }
    const failed = rows.filter((r) => !r.success).length;
    $("#summary").textContent = rows.length + " episodes, " + failed + " failed";
    renderTable();
  }

  // -- one episode's timeline: the state after each action --------------------------------
  function timeline(trace) {
    const scene = trace.scene;
    const actions = trace.events.filter((e) => e.kind === "action");
    const n = actions.length;
    const poses = [scene.start];
    const holding = [null];
    const objects = [scene.objects.map((o) => ({ cell: o.cell, parent: o.parent, flags: o.flags }))];
    for (const a of actions) {
      poses.push(a.pose);
      holding.push(a.holding || null);
      let objs = objects[objects.length - 1];
      if (a.changes) {
        objs = objs.slice();
        for (const c of a.changes) objs[c.i] = { cell: c.cell, parent: c.parent, flags: c.flags };
      }
      objects.push(objs);
    }
    // The exchange in force after each step and the sub-goal being worked on: walks belong
    // to the GotoLocation before the next interaction; an interaction done moves past its
    // sub-goal (as thinkbot.agent.trace.plan_at_each_step).
    const plan = new Array(n + 1).fill(null);
    plan[0] = { ex: null, ptr: 0 };
    let ex = null;
    let ptr = 0;
    for (const e of trace.events) {
      if (e.kind === "complete" && !e.peek) { ex = e; ptr = 0; }
      else if (e.kind === "action" && e.ok && !NAV.has(e.action) && ex) {
        for (let k = ptr; k < ex.subgoals.length; k++) {
          if (ex.subgoals[k].action === e.action) { ptr = k + 1; break; }
        }
      }
      if (e.t >= 0 && e.t <= n) plan[e.t] = { ex, ptr };
    }
    for (let k = 1; k <= n; k++) if (plan[k] === null) plan[k] = plan[k - 1];
    const completes = trace.events.filter((e) => e.kind === "complete");
    const localizes = trace.events.filter((e) => e.kind === "localize");
    const mentioned = new Set();
    for (const c of completes) {
      for (const s of c.subgoals) { mentioned.add(s.object); if (s.receptacle) mentioned.add(s.receptacle); }
    }
    return { n, poses, holding, objects, plan, completes, localizes, mentioned };
  }

  function lastAt(list, step, pred) {
    let found = null;
    for (const e of list) {
      if (e.t > step) break;
      if (!pred || pred(e)) found = e;
    }
    return found;
  }

  function decodeHeat(b64, h, w) {
    const raw = atob(b64);
    if (raw.length !== h * w) throw new Error("heatmap has " + raw.length + " cells, expected " + h * w);
    const out = new Float32Array(h * w);
    for (let i = 0; i < raw.length; i++) out[i] = raw.charCodeAt(i) / 255;
    return out;
  }

  // -- the player ---------------------------------------------------------------------
  class Player {
    constructor(container, trace, row) {
      this.trace = trace;
      this.row = row;
      this.tl = timeline(trace);
      this.step = 0;
      this.root = $("#player-template").content.firstElementChild.cloneNode(true);
      this.root.dataset.ablation = row.ablation;
      container.appendChild(this.root);
      this.canvas = $(".map", this.root);
      this.scrubber = $(".scrubber", this.root);
      this.scrubber.max = String(this.tl.n);
      this.heatCache = new Map();
      this.scene = trace.scene;
      this.openable = new Set(this.scene.openable);
      this.fixtureIds = new Set(this.scene.fixtures.map((f) => f.id));
      this.objIndex = new Map(this.scene.objects.map((o, i) => [o.id, i]));
      this.buildStatic();
      this.scrubber.addEventListener("input", () => { active = this; this.setStep(+this.scrubber.value); });
      $(".prev", this.root).addEventListener("click", () => { active = this; this.setStep(this.step - 1); });
      $(".next", this.root).addEventListener("click", () => { active = this; this.setStep(this.step + 1); });
      $(".show-heat", this.root).addEventListener("change", () => this.draw());
      $(".show-fog", this.root).addEventListener("change", () => this.draw());
      this.canvas.addEventListener("mousemove", (ev) => this.hover(ev));
      this.root.addEventListener("mousedown", () => { active = this; });
    }

    buildStatic() {
      const t = this.trace;
      const ep = t.episode;
      $(".title", this.root).textContent = ep.id + " \u00b7 " + ep.ablation;
      const end = t.end;
      const outcome = $(".outcome", this.root);
      outcome.appendChild(el("span", end.success ? "ok" : "fail", end.success ? "success" : "failed"));
      outcome.appendChild(document.createTextNode(
        " \u00b7 GC " + end.gc[0] + "/" + end.gc[1] + " \u00b7 " + end.path_len + " actions (expert " +
        ep.expert_len + ") \u00b7 " + end.complete_calls + " /complete, " + end.localize_calls + " /localize" +
        (end.failure ? " \u00b7 " + end.failure : "")));
      $(".goal", this.root).textContent = ep.goal + "  (" + ep.task_type + ", " + ep.split + ")";
      const steps = $(".steps", this.root);
      for (const s of ep.steps) steps.appendChild(el("li", "", s));
      // Canvas: as large as the column allows, cells at least 16 px.
      const sc = this.scene;
      const room = Math.max(320, Math.min(780, this.root.clientWidth - 24));
      this.px = Math.max(16, Math.min(36, Math.floor(room / sc.width)));
      const dpr = window.devicePixelRatio || 1;
      this.canvas.width = sc.width * this.px * dpr;
      this.canvas.height = sc.height * this.px * dpr;
      this.canvas.style.width = sc.width * this.px + "px";
      this.canvas.style.height = sc.height * this.px + "px";
      this.ctx = this.canvas.getContext("2d");
      this.ctx.scale(dpr, dpr);
      this.buildLegend();
      const log = $(".actions", this.root);
      this.logItems = [];
      for (const e of t.events) {
        if (e.kind === "action") {
          const li = el("li", e.ok ? "" : "failed",
            e.action + (e.object ? " " + e.object : "") + (e.ok ? "" : " \u2717 " + (e.message || "")));
          li.value = e.t;
          li.addEventListener("click", () => this.setStep(e.t));
          this.logItems[e.t] = li;
          log.appendChild(li);
        } else if (e.kind === "note" && !e.text.startsWith("complete step")) {
          log.appendChild(el("li", "note", "\u2022 " + e.text));
        }
      }
    }

    buildLegend() {
      const legend = $(".legend", this.root);
      const swatch = (color, label, round) => {
        const d = el("div");
        const s = el("span", "sw");
        s.style.background = color;
        if (round) s.style.borderRadius = "50%";
        d.appendChild(s);
        d.appendChild(document.createTextNode(label));
        legend.appendChild(d);
      };
      const fixtureClasses = new Set(this.scene.fixture_classes);
      const classes = [...new Set(this.scene.objects.map((o) => o.cls))].sort();
      for (const c of classes) if (fixtureClasses.has(c)) swatch(colorOf(c), c, false);
      for (const c of classes) if (!fixtureClasses.has(c)) swatch(colorOf(c), c, true);
      swatch(STYLE.agent, "agent (faces the point)", false);
      swatch(STYLE.wall, "wall", false);
      const ring = el("div");
      const rs = el("span", "sw");
      rs.style.borderRadius = "50%";
      rs.style.background = "transparent";
      rs.style.border = "2px solid #555";
      ring.appendChild(rs);
      ring.appendChild(document.createTextNode("inside a closed container"));
      legend.appendChild(ring);
      const heat = el("div");
      const ramp = el("span", "ramp");
      const [r, g, b] = STYLE.heat_rgb;
      ramp.style.background = "linear-gradient(to right, rgba(" + r + "," + g + "," + b + ",0), rgba(" +
        r + "," + g + "," + b + "," + STYLE.heat_alpha + "))";
      heat.appendChild(ramp);
      heat.appendChild(document.createTextNode("localizer heatmap (low \u2192 high)"));
      legend.appendChild(heat);
      swatch("rgba(40,40,40,0.45)", "not yet explored", false);
      const path = el("div");
      const ps = el("span", "sw");
      ps.style.background = "repeating-linear-gradient(90deg,#111 0 4px,#fff 4px 7px)";
      path.appendChild(ps);
      path.appendChild(document.createTextNode("path so far"));
      legend.appendChild(path);
    }

    heatAt(ev) {
      if (!this.heatCache.has(ev)) this.heatCache.set(ev, decodeHeat(ev.heat, this.scene.height, this.scene.width));
      return this.heatCache.get(ev);
    }

    setStep(s) {
      s = Math.max(0, Math.min(this.tl.n, Math.round(s)));
      this.step = s;
      this.scrubber.value = String(s);
      $(".step-label", this.root).textContent = "step " + s + " / " + this.tl.n;
      this.draw();
      this.describe();
      updateHash();
    }

    hidden(objs, i) {
      let o = objs[i];
      let guard = 0;
      while (o.parent !== null && guard++ < 16) {
        const pi = this.objIndex.get(o.parent);
        const parent = objs[pi];
        if (this.openable.has(this.scene.objects[pi].cls) && !parent.flags.includes("o")) return true;
        o = parent;
      }
      return false;
    }

    draw() {
      const ctx = this.ctx;
      const p = this.px;
      const sc = this.scene;
      const s = this.step;
      const objs = this.tl.objects[s];
      ctx.fillStyle = STYLE.floor;
      ctx.fillRect(0, 0, sc.width * p, sc.height * p);
      ctx.fillStyle = STYLE.wall;
      sc.walls.forEach((line, y) => {
        for (let x = 0; x < line.length; x++) if (line[x] === "#") ctx.fillRect(x * p, y * p, p, p);
      });
      // Fixtures: coloured cells, a dark border while closed, a white inset while open.
      for (const f of sc.fixtures) {
        const i = this.objIndex.get(f.id);
        const flags = objs[i].flags;
        const openable = this.openable.has(f.cls);
        for (const [x, y] of f.cells) {
          ctx.fillStyle = colorOf(f.cls);
          ctx.fillRect(x * p, y * p, p, p);
          if (openable && !flags.includes("o")) {
            ctx.strokeStyle = "#1e1e1e";
            ctx.lineWidth = 2;
            ctx.strokeRect(x * p + 1, y * p + 1, p - 2, p - 2);
          } else if (openable) {
            ctx.fillStyle = "#ffffff";
            ctx.fillRect(x * p + p / 4, y * p + p / 4, p / 2, p / 2);
          }
        }
        if (flags.includes("n")) {
          const [x0, y0] = f.cells[0];
          ctx.fillStyle = "#ffdc00";
          ctx.beginPath();
          ctx.arc(x0 * p + p - 6, y0 * p + 6, 4, 0, 2 * Math.PI);
          ctx.fill();
        }
      }
      if ($(".show-fog", this.root).checked) {
        ctx.fillStyle = "rgba(40,40,40,0.45)";
        const ex = this.trace.explored_at;
        for (let y = 0; y < sc.height; y++) {
          for (let x = 0; x < sc.width; x++) {
            const at = ex[y * sc.width + x];
            if (at < 0 || at > s) ctx.fillRect(x * p, y * p, p, p);
          }
        }
      }
      const loc = lastAt(this.tl.localizes, s);
      if (loc && $(".show-heat", this.root).checked) {
        const heat = this.heatAt(loc);
        const [r, g, b] = STYLE.heat_rgb;
        for (let y = 0; y < sc.height; y++) {
          for (let x = 0; x < sc.width; x++) {
            const v = heat[y * sc.width + x];
            if (v <= 0.02) continue;
            ctx.fillStyle = "rgba(" + r + "," + g + "," + b + "," + (v * STYLE.heat_alpha).toFixed(3) + ")";
            ctx.fillRect(x * p, y * p, p, p);
          }
        }
        ctx.lineWidth = 2;
        loc.top_k.forEach(([x, y], k) => {
          ctx.strokeStyle = "rgb(" + r + "," + g + "," + b + ")";
          ctx.strokeRect(x * p + 1, y * p + 1, p - 2, p - 2);
          if (k < 3) label(ctx, String(k + 1), x * p + p - 8, y * p + 10, "rgb(" + r + "," + g + "," + b + ")", 11);
        });
      }
      // Fixture names over their cells.
      const fontPx = Math.max(10, Math.min(13, Math.floor(p * 0.42)));
      for (const f of sc.fixtures) {
        const xs = f.cells.map((c) => c[0]);
        const ys = f.cells.map((c) => c[1]);
        const cx = (Math.min(...xs) + Math.max(...xs) + 1) / 2 * p;
        const cy = Math.min(...ys) * p + fontPx + 1;
        const roomPx = (Math.max(...xs) - Math.min(...xs) + 1) * p - 2; // neighbours start there
        const [text, size] = fitting(ctx, f.cls, roomPx, fontPx);
        label(ctx, text, cx, cy, "#000", size, "center");
      }
      // Objects: discs (rings when hidden in a closed container), names for those the
      // sub-goals mention.
      const perCell = new Map();
      const r = Math.max(3, Math.floor(p / 6));
      sc.objects.forEach((o, i) => {
        if (this.fixtureIds.has(o.id)) return;
        const st = objs[i];
        if (!st.cell) return;
        const key = st.cell[0] + "," + st.cell[1];
        const k = perCell.get(key) || 0;
        perCell.set(key, k + 1);
        const cx = st.cell[0] * p + r + 2 + (k % 3) * (2 * r + 2);
        const cy = st.cell[1] * p + p - r - 2 - Math.floor(k / 3) % 3 * (2 * r + 2);
        ctx.beginPath();
        ctx.arc(cx, cy, r, 0, 2 * Math.PI);
        if (this.hidden(objs, i)) {
          ctx.strokeStyle = colorOf(o.cls);
          ctx.lineWidth = 2;
          ctx.stroke();
        } else {
          ctx.fillStyle = colorOf(o.cls);
          ctx.fill();
          ctx.strokeStyle = "#141414";
          ctx.lineWidth = 1;
          ctx.stroke();
        }
        if (this.tl.mentioned.has(o.cls) && k === 0) {
          label(ctx, o.cls, st.cell[0] * p + p / 2, st.cell[1] * p + p + fontPx - 2, "#000", fontPx - 1, "center");
        }
      });
      // The path so far, then the agent.
      const poses = this.tl.poses;
      if (s > 0) {
        ctx.beginPath();
        for (let k = 0; k <= s; k++) {
          const [x, y] = poses[k];
          if (k === 0) ctx.moveTo(x * p + p / 2, y * p + p / 2);
          else ctx.lineTo(x * p + p / 2, y * p + p / 2);
        }
        ctx.setLineDash([]);
        ctx.strokeStyle = "rgba(255,255,255,0.9)";
        ctx.lineWidth = 4;
        ctx.stroke();
        ctx.setLineDash([5, 3]);
        ctx.strokeStyle = "#111";
        ctx.lineWidth = 2;
        ctx.stroke();
        ctx.setLineDash([]);
      }
      const [ax, ay, heading] = poses[s];
      const m = p / 8;
      const x0 = ax * p;
      const y0 = ay * p;
      const tri = {
        N: [[x0 + p / 2, y0 + m], [x0 + m, y0 + p - m], [x0 + p - m, y0 + p - m]],
        S: [[x0 + p / 2, y0 + p - m], [x0 + m, y0 + m], [x0 + p - m, y0 + m]],
        E: [[x0 + p - m, y0 + p / 2], [x0 + m, y0 + m], [x0 + m, y0 + p - m]],
        W: [[x0 + m, y0 + p / 2], [x0 + p - m, y0 + m], [x0 + p - m, y0 + p - m]],
      }[heading];
      ctx.beginPath();
      ctx.moveTo(tri[0][0], tri[0][1]);
      ctx.lineTo(tri[1][0], tri[1][1]);
      ctx.lineTo(tri[2][0], tri[2][1]);
      ctx.closePath();
      ctx.fillStyle = STYLE.agent;
      ctx.fill();
      ctx.strokeStyle = "#500000";
      ctx.lineWidth = 1;
      ctx.stroke();
    }

    describe() {
      const s = this.step;
      const { ex, ptr } = this.tl.plan[s];
      const steps = $(".steps", this.root).children;
      for (let k = 0; k < steps.length; k++) steps[k].classList.toggle("current", ex !== null && ex.step === k);
      const thought = $(".thought", this.root);
      const subgoals = $(".subgoals", this.root);
      subgoals.textContent = "";
      const exchange = $(".exchange", this.root);
      exchange.textContent = "";
      if (ex === null) {
        thought.textContent = "(no /complete exchange yet)";
      } else {
        const nth = this.tl.completes.indexOf(ex) + 1;
        exchange.textContent = "\u00b7 /complete #" + nth + " at step " + ex.t + ", human step " +
          (ex.step + 1) + ", " + ex.observed.length + " objects observed, " + ex.backend;
        if (ex.fallback && ex.fallback.used) {
          exchange.appendChild(el("span", "badge fallback", "fallback: " + (ex.fallback.reason || "")));
        }
        thought.textContent = ex.thought;
        ex.subgoals.forEach((sg, k) => {
          const li = el("li", (sg.recovered ? "recovered" : "") + (k === ptr ? " current" : ""));
          li.appendChild(el("span", "sg", sg.action + " " + sg.object + (sg.receptacle ? " \u2192 " + sg.receptacle : "")));
          if (sg.recovered) li.appendChild(el("span", "badge", "recovered"));
          if (sg.text) li.appendChild(el("div", "hint", sg.text));
          subgoals.appendChild(li);
        });
      }
      const loc = lastAt(this.tl.localizes, s);
      const lp = $(".localize", this.root);
      if (loc === null) {
        lp.textContent = "(no /localize call yet)";
      } else {
        const top = loc.top_k.slice(0, 3).map(([x, y, sc]) => "(" + x + "," + y + ") " + sc.toFixed(3)).join(", ");
        lp.textContent = "\u201c" + loc.text + "\u201d \u2192 " + (loc.target || "?") + " at step " + loc.t +
          " \u00b7 uncertainty " + loc.uncertainty.toFixed(2) + " \u00b7 " + loc.model + " \u00b7 top: " + top;
      }
      const held = this.tl.holding[s];
      const log = $(".actions", this.root);
      for (const li of log.querySelectorAll("li.current")) li.classList.remove("current");
      const cur = this.logItems[s];
      if (cur) {
        cur.classList.add("current");
        log.scrollTop = Math.max(0, cur.offsetTop - log.offsetTop - log.clientHeight / 2);
      }
      $(".step-label", this.root).textContent = "step " + s + " / " + this.tl.n + (held ? " \u00b7 holding " + held : "");
    }

    hover(ev) {
      const rect = this.canvas.getBoundingClientRect();
      const x = Math.floor((ev.clientX - rect.left) / this.px);
      const y = Math.floor((ev.clientY - rect.top) / this.px);
      const objs = this.tl.objects[this.step];
      const names = [];
      this.scene.objects.forEach((o, i) => {
        const c = objs[i].cell;
        const cells = this.fixtureIds.has(o.id) ? this.scene.fixtures.find((f) => f.id === o.id).cells : c ? [c] : [];
        if (cells.some(([cx, cy]) => cx === x && cy === y)) names.push(o.id + (this.hidden(objs, i) ? " (hidden)" : ""));
      });
      this.canvas.title = "(" + x + ", " + y + ")" + (names.length ? ": " + names.join(", ") : "");
    }
  }

  function label(ctx, text, x, y, color, size, align) {
    ctx.font = "600 " + size + "px system-ui, sans-serif";
    ctx.textAlign = align || "left";
    ctx.lineWidth = 3;
    ctx.strokeStyle = "rgba(255,255,255,0.9)";
    ctx.strokeText(text, x, y);
    ctx.fillStyle = color;
    ctx.fillText(text, x, y);
  }

  // The full name if it fits over the fixture (a size smaller if need be), else its
  // initials: the legend spells every class out (as thinkbot.sim.render does).
  function fitting(ctx, cls, room, size) {
    for (const [text, s] of [[cls, size], [cls, size - 2]]) {
      ctx.font = "600 " + s + "px system-ui, sans-serif";
      if (ctx.measureText(text).width <= room) return [text, s];
    }
    return [DATA.labels[cls] || cls.slice(0, 2), size];
  }

  function colorOf(cls) {
    return DATA.colors[cls] || "#888888";
  }

  // -- page state -------------------------------------------------------------------------
  let players = [];
  let active = null;

  function counterparts(index) {
    const r = rows[index];
    return rows.filter((o) => o.id === r.id && o.index !== index);
  }

  async function openEpisode(index, compareAblation, step) {
    selected = index;
    renderTable();
    const others = counterparts(index);
    const cmp = $("#compare");
    cmp.textContent = "";
    cmp.appendChild(el("option", "", "nothing")).value = "";
    for (const o of others) cmp.appendChild(el("option", "", o.ablation)).value = o.ablation;
    if (compareAblation === undefined) {
      // Full against no-completer shows what the recovery did; otherwise the first other row.
      const mine = rows[index].ablation;
      const prefer = mine === "full" ? "no-completer" : "full";
      const pick = others.find((o) => o.ablation === prefer) || others[0];
      compareAblation = pick ? pick.ablation : "";
    }
    cmp.value = compareAblation;
    const second = others.find((o) => o.ablation === compareAblation);
    const wanted = [rows[index]].concat(second ? [second] : []);
    const traces = await Promise.all(wanted.map((r) => loadTrace(r.index)));
    const row = $("#player-row");
    row.textContent = "";
    players = traces.map((t, k) => {
      const holder = el("div");
      holder.style.flex = "1 1 0";
      holder.style.minWidth = "0";
      row.appendChild(holder);
      return new Player(holder, t, wanted[k]);
    });
    active = players[0];
    for (const pl of players) pl.setStep(step || 0);
    document.body.dataset.ready = "1";
  }

  function updateHash() {
    if (!players.length) return;
    const p0 = players[0];
    const parts = ["ep=" + encodeURIComponent(p0.row.id), "ablation=" + encodeURIComponent(p0.row.ablation),
      "step=" + p0.step];
    if (players[1]) parts.push("compare=" + encodeURIComponent(players[1].row.ablation));
    history.replaceState(null, "", "#" + parts.join("&"));
  }

  function fromHash() {
    const q = new URLSearchParams(location.hash.slice(1));
    const id = q.get("ep");
    if (id === null) return null;
    const ablation = q.get("ablation");
    const r = rows.find((o) => o.id === id && (ablation === null || o.ablation === ablation));
    if (!r) return null;
    return { index: r.index, compare: q.has("compare") ? q.get("compare") : undefined, step: +(q.get("step") || 0) };
  }

  document.addEventListener("keydown", (ev) => {
    if (!active || ev.target instanceof HTMLInputElement && ev.target.type !== "range" ||
        ev.target instanceof HTMLSelectElement) return;
    const by = ev.shiftKey ? 10 : 1;
    const moves = { ArrowRight: by, ArrowLeft: -by, Home: -1e9, End: 1e9 };
    if (!(ev.key in moves)) return;
    ev.preventDefault();
    active.setStep(active.step + moves[ev.key]);
  });

  $("#compare").addEventListener("change", () => {
    if (selected !== null) openEpisode(selected, $("#compare").value, players.length ? players[0].step : 0);
  });

  setupTable();
  const start = fromHash();
  if (start) {
    openEpisode(start.index, start.compare, start.step);
  } else if (rows.length) {
    openEpisode(visibleRows()[0].index, undefined, 0);
  }
})();
