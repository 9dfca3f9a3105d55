import java.io.File;
import java.io.FileOutputStream;
import java.io.OutputStream;

import org.semanticweb.owlapi.apibinding.OWLManager;
import org.semanticweb.owlapi.formats.TurtleDocumentFormat;
import org.semanticweb.owlapi.model.AxiomType;
import org.semanticweb.owlapi.model.OWLOntology;
import org.semanticweb.owlapi.model.OWLOntologyManager;
import org.semanticweb.owlapi.profiles.OWL2DLProfile;
import org.semanticweb.owlapi.profiles.OWLProfileReport;
import org.semanticweb.owlapi.profiles.OWLProfileViolation;

/**
 * What Protégé would do with an ontology, through the OWL API it is built on.
 *
 * <pre>
 *   profile FILE        print OWL 2 DL profile violations and counts; exit 1 on any violation
 *   resave FILE OUT     load FILE and save it as Turtle to OUT, as Protégé's "Save" does
 * </pre>
 */
public final class OntologyTool {
    private OntologyTool() {}

    public static void main(String[] args) throws Exception {
        if (args.length < 2) {
            System.err.println("usage: OntologyTool profile FILE | resave FILE OUT");
            System.exit(2);
        }
        OWLOntologyManager manager = OWLManager.createOWLOntologyManager();
        OWLOntology ontology = manager.loadOntologyFromOntologyDocument(new File(args[1]));
        switch (args[0]) {
            case "profile": {
                OWLProfileReport report = new OWL2DLProfile().checkOntology(ontology);
                for (OWLProfileViolation v : report.getViolations()) {
                    System.out.println("violation: " + v);
                }
                System.out.println("axioms: " + ontology.getAxiomCount());
                System.out.println("logical_axioms: " + ontology.getLogicalAxiomCount());
                System.out.println("classes: " + ontology.getClassesInSignature().size());
                System.out.println("individuals: " + ontology.getIndividualsInSignature().size());
                System.out.println("subclass_axioms: " + ontology.getAxiomCount(AxiomType.SUBCLASS_OF));
                System.out.println("violations: " + report.getViolations().size());
                System.exit(report.isInProfile() ? 0 : 1);
                break;
            }
            case "resave": {
                try (OutputStream out = new FileOutputStream(args[2])) {
                    manager.saveOntology(ontology, new TurtleDocumentFormat(), out);
                }
                break;
            }
            default:
                System.err.println("unknown command " + args[0]);
                System.exit(2);
        }
    }
}
