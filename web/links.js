// Share links: the work packed into a URL's fragment.
//
// A link that carries the work on the screen: `#w=` and the base64url of the raw-deflated
// JSON {instance, plan?, label?, round?}, the instance and plan in their file formats. Links
// longer than LINK_LIMIT are refused with a message: browsers, servers and chat programs
// cut longer URLs.
export const LINK_LIMIT = 60000;

export async function deflated(text) {
  const stream = new Blob([text]).stream().pipeThrough(new CompressionStream('deflate-raw'));
  const bytes = new Uint8Array(await new Response(stream).arrayBuffer());
  let binary = '';
  for (let i = 0; i < bytes.length; i += 0x8000) binary += String.fromCharCode(...bytes.subarray(i, i + 0x8000));
  return btoa(binary).replace(/\+/g, '-').replace(/\//g, '_').replace(/=+$/, '');
}

export async function inflated(code) {
  let binary;
  try {
    binary = atob(code.replace(/-/g, '+').replace(/_/g, '/'));
  } catch {
    throw new Error('The link is damaged: its data is not base64url.');
  }
  const bytes = Uint8Array.from(binary, (c) => c.charCodeAt(0));
  try {
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream('deflate-raw'));
    return await new Response(stream).text();
  } catch {
    throw new Error('The link is damaged: its data does not decompress (was it cut short?).');
  }
}
