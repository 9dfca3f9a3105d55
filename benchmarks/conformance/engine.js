// An rdf-test-suite engine that runs every test against a live SPARQL 1.1 Protocol endpoint.
//   QUERY_URL, UPDATE_URL: the endpoint's query and update URLs (they may be the same).
// Each evaluation test wipes the store (CLEAR ALL) and loads the test's data with INSERT DATA,
// so point it at a scratch instance only.
const { QueryResultBindings, QueryResultBoolean, QueryResultQuads } = require('rdf-test-suite');
const { SparqlJsonParser } = require('sparqljson-parse');
const N3 = require('n3');

const QUERY_URL = process.env.QUERY_URL;
const UPDATE_URL = process.env.UPDATE_URL || QUERY_URL;
if (!QUERY_URL) throw new Error('set QUERY_URL (and UPDATE_URL if it differs)');

function term(t) {
  if (t.termType === 'NamedNode') return `<${t.value}>`;
  if (t.termType === 'BlankNode') return `_:${t.value}`;
  if (t.termType === 'Literal') {
    const v = JSON.stringify(t.value);
    if (t.language) return `${v}@${t.language}`;
    return `${v}^^<${t.datatype.value}>`;
  }
  throw new Error(`unexpected term ${t.termType}`);
}

async function post(url, body, contentType, accept) {
  const headers = { 'Content-Type': contentType };
  if (accept) headers.Accept = accept;
  const res = await fetch(url, { method: 'POST', body, headers });
  const text = await res.text();
  if (!res.ok) {
    const err = new Error(`${res.status}: ${text.slice(0, 500)}`);
    err.status = res.status;
    throw err;
  }
  return { res, text };
}

async function load(data) {
  const byGraph = new Map();
  for (const q of data) {
    const g = q.graph.termType === 'DefaultGraph' ? '' : q.graph.value;
    if (!byGraph.has(g)) byGraph.set(g, []);
    byGraph.get(g).push(`${term(q.subject)} ${term(q.predicate)} ${term(q.object)} .`);
  }
  let body = 'CLEAR ALL';
  if (byGraph.size) {
    const parts = [];
    for (const [g, triples] of byGraph) {
      parts.push(g ? `GRAPH <${g}> {\n${triples.join('\n')}\n}` : triples.join('\n'));
    }
    body += ' ; INSERT DATA {\n' + parts.join('\n') + '\n}';
  }
  await post(UPDATE_URL, body, 'application/sparql-update');
}

function withBase(query, baseIRI) {
  return baseIRI ? `BASE <${baseIRI}>\n${query}` : query;
}

async function runQuery(query, options) {
  const accept = 'application/sparql-results+json, application/n-triples;q=0.9';
  const { res, text } = await post(QUERY_URL, withBase(query, options.baseIRI), 'application/sparql-query', accept);
  const type = (res.headers.get('content-type') || '').split(';')[0].trim();
  if (type === 'application/n-triples' || type === 'text/plain') {
    const quads = new N3.Parser({ format: 'N-Triples' }).parse(text);
    return new QueryResultQuads(quads);
  }
  const json = JSON.parse(text);
  if ('boolean' in json) return new QueryResultBoolean(json.boolean);
  const parser = new SparqlJsonParser({ prefixVariableQuestionMark: true });
  const bindings = parser.parseJsonResults(json);
  const variables = (json.head.vars || []).map((v) => `?${v}`);
  return new QueryResultBindings(variables, bindings, !!options.checkOrder);
}

module.exports = {
  // syntax tests: the endpoint must accept positive tests and refuse negative ones with 400
  parse: async function (queryString, options) {
    try {
      await post(QUERY_URL, withBase(queryString, options.baseIRI), 'application/sparql-query',
        'application/sparql-results+json, application/n-triples;q=0.9');
      return;
    } catch (e) {
      if (e.status !== 400) throw e;
    }
    // maybe an update: parsed (and run) against the scratch store
    await post(UPDATE_URL, withBase(queryString, options.baseIRI), 'application/sparql-update');
  },
  query: async function (data, queryString, options) {
    await load(data);
    return runQuery(queryString, options);
  },
  update: async function (data, queryString, options) {
    await load(data);
    await post(UPDATE_URL, withBase(queryString, options.baseIRI), 'application/sparql-update');
    const { text } = await post(QUERY_URL,
      'SELECT ?s ?p ?o ?g WHERE { { ?s ?p ?o } UNION { GRAPH ?g { ?s ?p ?o } } }',
      'application/sparql-query', 'application/sparql-results+json');
    const rows = new SparqlJsonParser({ prefixVariableQuestionMark: true }).parseJsonResults(JSON.parse(text));
    const df = N3.DataFactory;
    return rows.map((r) => df.quad(r['?s'], r['?p'], r['?o'], r['?g'] || df.defaultGraph()));
  },
  startProtocolEndpoint: async () => ({ endpoint: QUERY_URL, close: async () => {} }),
  startServiceDescriptionEndpoint: async () => ({ endpoint: QUERY_URL, close: async () => {} }),
};
