// Terrain presets of the page as scenario TOML, shared by the page and its worker: the worker
// places a feature ahead of the walk as it is when the command arrives, not as the page last saw it.

// kind: 'step:<height m>', 'slope:<grade>' or 'rough:<amplitude m>'; x: where it starts [m]
export function terrainToml(kind, x) {
  const at = Math.max(0, x).toFixed(3);
  const [what, v] = kind.split(':');
  if (what === 'step') return `format = 1\nname = "step"\n[[terrain.step]]\nx = ${at}\nheight = ${v}\n`;
  if (what === 'slope') return `format = 1\nname = "slope"\n[[terrain.slope]]\nx = ${at}\ngrade = ${v}\n`;
  const end = (+at + 30).toFixed(3);
  return `format = 1\nname = "rough"\n[[terrain.rough]]\nx_start = ${at}\nx_end = ${end}\namplitude = ${v}\nsegment = 0.5\nseed = ${1 + Math.floor(+at)}\n`;
}
