// Fetches a 3D Gaussian Splatting .ply and checks it before the splat library sees it, so that a
// missing, truncated or foreign file is reported with its name and the reason (the library would
// log an exception, or show nothing).
const REQUIRED = ['x', 'y', 'z', 'f_dc_0', 'f_dc_1', 'f_dc_2', 'opacity', 'scale_0', 'scale_1',
  'scale_2', 'rot_0', 'rot_1', 'rot_2', 'rot_3'];

export class PlyError extends Error {}

// Returns {bytes, count, properties} of a binary little-endian vertex-only float .ply.
export function checkGaussianPly(url, buffer) {
  const bytes = new Uint8Array(buffer);
  const fail = (why) => {
    throw new PlyError(`${url}: ${why}`);
  };
  const head = new TextDecoder('latin1').decode(bytes.subarray(0, Math.min(bytes.length, 65536)));
  if (!head.startsWith('ply\n')) fail('not a .ply file (no "ply" magic line)');
  const end = head.indexOf('end_header\n');
  if (end < 0) fail('header has no end_header line');
  const lines = head.slice(0, end).split('\n').map((l) => l.trim()).filter(Boolean);
  let count = -1;
  let inVertex = false;
  const properties = [];
  for (const line of lines.slice(1)) {
    const words = line.split(/\s+/);
    if (words[0] === 'format' && words[1] !== 'binary_little_endian') {
      fail(`format ${words[1]} (expected binary_little_endian)`);
    } else if (words[0] === 'element') {
      inVertex = words[1] === 'vertex';
      if (inVertex) count = Number(words[2]);
      else if (Number(words[2]) > 0) fail(`unexpected element "${words[1]}"`);
    } else if (words[0] === 'property' && inVertex) {
      if (words[1] !== 'float' && words[1] !== 'float32') {
        fail(`property ${words[2]} is ${words[1]} (expected float)`);
      }
      properties.push(words[2]);
    }
  }
  if (!Number.isInteger(count) || count < 0) fail('no vertex element with a count');
  if (count === 0) fail('has no Gaussians');
  const missing = REQUIRED.filter((p) => !properties.includes(p));
  if (missing.length) fail(`missing properties ${missing.join(', ')}`);
  const bodyStart = end + 'end_header\n'.length;
  const expected = bodyStart + count * properties.length * 4;
  if (bytes.length < expected) {
    fail(`truncated: ${bytes.length} bytes, the header promises ${expected}`);
  }
  return { bytes, count, properties };
}

export async function fetchGaussianPly(url) {
  let response;
  try {
    response = await fetch(url, { cache: 'no-store' });
  } catch (e) {
    throw new PlyError(`${url}: cannot be fetched (${e.message})`);
  }
  if (!response.ok) throw new PlyError(`${url}: HTTP ${response.status} ${response.statusText}`);
  return checkGaussianPly(url, await response.arrayBuffer());
}
