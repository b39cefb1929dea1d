// The VS Code client of mechc's language server: it starts `mechc lsp` (the command in the
// `mechc.command` setting) over stdio for every `.mech` file, and restarts it when that
// setting changes. Everything else (diagnostics, hover, completion, ...) is the server's.
"use strict";

const vscode = require("vscode");
const { LanguageClient, TransportKind } = require("vscode-languageclient/node");

let client = null;

function serverOptions() {
  const config = vscode.workspace.getConfiguration("mechc");
  const words = config.get("command", ["mechc", "lsp"]);
  const [command, ...args] = words.length ? words : ["mechc", "lsp"];
  return { command, args, transport: TransportKind.stdio };
}

async function start(context) {
  const config = vscode.workspace.getConfiguration("mechc");
  client = new LanguageClient(
    "mechc",
    "mechc language server",
    serverOptions(),
    {
      documentSelector: [
        { scheme: "file", language: "mech" },
        { scheme: "untitled", language: "mech" },
      ],
      initializationOptions: { debounce_ms: config.get("debounceMs", 30) },
      synchronize: {
        fileEvents: vscode.workspace.createFileSystemWatcher("**/*.mech"),
      },
    },
  );
  try {
    await client.start();
  } catch (err) {
    vscode.window.showErrorMessage(
      `mechc: cannot start \`${serverOptions().command} lsp\` (${err}). ` +
        "Install mechc (pip install mechc) or set `mechc.command`.",
    );
  }
}

async function activate(context) {
  await start(context);
  context.subscriptions.push(
    vscode.workspace.onDidChangeConfiguration(async (event) => {
      if (event.affectsConfiguration("mechc")) {
        if (client) {
          await client.stop();
        }
        await start(context);
      }
    }),
  );
}

async function deactivate() {
  if (client) {
    await client.stop();
  }
}

module.exports = { activate, deactivate };
